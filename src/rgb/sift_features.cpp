#include "btrf/rgb/sift_features.h"

#include <cmath>

#include <Eigen/Eigenvalues>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "btrf/error.h"

namespace btrf {

void SiftOptions::validate() const {
  if (max_keypoints < 0) throw Error("max_keypoints must be >= 0");
  if (octave_layers < 1 || octave_layers > 10) throw Error("octave_layers must be in [1, 10]");
  if (!(contrast_threshold > 0.0) || !std::isfinite(contrast_threshold))
    throw Error("contrast_threshold must be positive");
  if (!(edge_threshold > 0.0) || !std::isfinite(edge_threshold)) throw Error("edge_threshold must be positive");
  if (!(sigma > 0.0) || !std::isfinite(sigma)) throw Error("sigma must be positive");
  if (!(image_scale > 0.05 && image_scale <= 4.0)) throw Error("image_scale must be in (0.05, 4]");
}

SiftKeypoints detectRootSift(const cv::Mat& image, const SiftOptions& options) {
  options.validate();
  if (image.empty()) throw Error("SIFT: empty image");
  if (image.depth() != CV_8U || (image.channels() != 3 && image.channels() != 1))
    throw Error("SIFT: the image must be 8-bit BGR or grey");
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else
    grey = image;
  if (options.image_scale != 1.0)
    cv::resize(grey, grey, cv::Size(), options.image_scale, options.image_scale, cv::INTER_AREA);
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create(options.max_keypoints, options.octave_layers, options.contrast_threshold,
                                            options.edge_threshold, options.sigma);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  sift->detectAndCompute(grey, cv::noArray(), keypoints, descriptors);
  SiftKeypoints out;
  out.root_sift.create(static_cast<int>(keypoints.size()), kSiftSize, CV_32F);
  int kept = 0;
  for (size_t i = 0; i < keypoints.size(); ++i) {
    const float* d = descriptors.ptr<float>(static_cast<int>(i));
    double l1 = 0.0;
    for (int k = 0; k < kSiftSize; ++k) l1 += std::fabs(d[k]);
    if (!(l1 > 0.0)) continue;
    float* r = out.root_sift.ptr<float>(kept);
    for (int k = 0; k < kSiftSize; ++k) r[k] = static_cast<float>(std::sqrt(std::fabs(d[k]) / l1));
    // Pixel centres: x_original + 0.5 = (x_scaled + 0.5) / scale.
    const float inv = static_cast<float>(1.0 / options.image_scale);
    out.pixels.emplace_back((keypoints[i].pt.x + 0.5f) * inv - 0.5f, (keypoints[i].pt.y + 0.5f) * inv - 0.5f);
    out.sizes.push_back(keypoints[i].size * inv);
    ++kept;
  }
  out.root_sift = out.root_sift.rowRange(0, kept).clone();
  return out;
}

DescriptorProjection::DescriptorProjection(std::vector<float> mean, std::vector<float> basis, int dims)
    : dims_(dims), mean_(std::move(mean)), basis_(std::move(basis)) {
  if (dims < 1 || dims > kSiftSize) throw Error("descriptor dims must be in [1, 128]");
  if (basis_.empty()) {
    if (dims != kSiftSize || !mean_.empty()) throw Error("an identity projection is 128-d without a mean");
    return;
  }
  if (mean_.size() != static_cast<size_t>(kSiftSize) || basis_.size() != static_cast<size_t>(dims) * kSiftSize)
    throw Error("descriptor projection: mean must hold 128 values and the basis dims x 128");
}

void DescriptorProjection::project(const float* x, float* out) const {
  if (basis_.empty()) {
    for (int k = 0; k < kSiftSize; ++k) out[k] = x[k];
    return;
  }
  float centred[kSiftSize];
  for (int k = 0; k < kSiftSize; ++k) centred[k] = x[k] - mean_[k];
  double norm2 = 0.0;
  for (int r = 0; r < dims_; ++r) {
    const float* b = basis_.data() + static_cast<size_t>(r) * kSiftSize;
    float s = 0.f;
    for (int k = 0; k < kSiftSize; ++k) s += b[k] * centred[k];
    out[r] = s;
    norm2 += static_cast<double>(s) * s;
  }
  const float inv = norm2 > 0.0 ? static_cast<float>(1.0 / std::sqrt(norm2)) : 0.f;
  for (int r = 0; r < dims_; ++r) out[r] *= inv;
}

std::vector<float> DescriptorProjection::projectAll(const cv::Mat& root_sift) const {
  if (root_sift.empty()) return {};
  if (root_sift.type() != CV_32F || root_sift.cols != kSiftSize) throw Error("RootSIFT rows must be 128 floats");
  std::vector<float> out(static_cast<size_t>(root_sift.rows) * dims_);
  for (int i = 0; i < root_sift.rows; ++i)
    project(root_sift.ptr<float>(i), out.data() + static_cast<size_t>(i) * dims_);
  return out;
}

DescriptorProjection learnPcaProjection(const cv::Mat& root_sift, int dims) {
  if (dims < 1 || dims > kSiftSize) throw Error("descriptor dims must be in [1, 128]");
  if (dims == kSiftSize) return DescriptorProjection();
  if (root_sift.type() != CV_32F || root_sift.cols != kSiftSize) throw Error("RootSIFT rows must be 128 floats");
  if (root_sift.rows < 2) throw Error("PCA needs at least 2 descriptors");
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(kSiftSize);
  for (int i = 0; i < root_sift.rows; ++i)
    mean += Eigen::Map<const Eigen::VectorXf>(root_sift.ptr<float>(i), kSiftSize).cast<double>();
  mean /= root_sift.rows;
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(kSiftSize, kSiftSize);
  for (int i = 0; i < root_sift.rows; ++i) {
    const Eigen::VectorXd c =
        Eigen::Map<const Eigen::VectorXf>(root_sift.ptr<float>(i), kSiftSize).cast<double>() - mean;
    cov.selfadjointView<Eigen::Lower>().rankUpdate(c);
  }
  cov = cov.selfadjointView<Eigen::Lower>();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  std::vector<float> basis(static_cast<size_t>(dims) * kSiftSize), mean_f(kSiftSize);
  for (int k = 0; k < kSiftSize; ++k) mean_f[k] = static_cast<float>(mean[k]);
  for (int r = 0; r < dims; ++r) {
    Eigen::VectorXd v = eig.eigenvectors().col(kSiftSize - 1 - r);  // eigenvalues ascend
    Eigen::Index at;
    v.cwiseAbs().maxCoeff(&at);
    if (v[at] < 0) v = -v;
    for (int k = 0; k < kSiftSize; ++k) basis[static_cast<size_t>(r) * kSiftSize + k] = static_cast<float>(v[k]);
  }
  return DescriptorProjection(std::move(mean_f), std::move(basis), dims);
}

}  // namespace btrf
