#pragma once
// Local features of the RGB-only pipeline (Meng et al. 2017, Outdoor Camera Relocalization): SIFT keypoints
// (cv::SIFT) with RootSIFT descriptors (Arandjelovic and Zisserman 2012: L1-normalise, square root, so the
// descriptor has unit L2 norm and Euclidean distance equals the Hellinger kernel), optionally projected onto
// a PCA basis learned at training time (stored in the model) and L2-normalised again.
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace btrf {

constexpr int kSiftSize = 128;

struct SiftOptions {
  int max_keypoints = 0;  // cv::SIFT nfeatures: the strongest N (0: all)
  int octave_layers = 3;
  double contrast_threshold = 0.04;
  double edge_threshold = 10.0;
  double sigma = 1.6;
  // The image is resized by this factor before detection (keypoints are reported in the original pixels).
  // cv::SIFT always doubles the image first; 0.5 undoes that and costs about a quarter of the time.
  double image_scale = 1.0;
  void validate() const;  // throws btrf::Error
};

struct SiftKeypoints {
  std::vector<Eigen::Vector2f> pixels;  // sub-pixel positions, (u, v)
  std::vector<float> sizes;             // keypoint diameter, pixels
  cv::Mat root_sift;                    // N x 128 CV_32F, unit rows
};

// Detects SIFT keypoints of an 8-bit BGR or grey image. Throws btrf::Error on an empty or wrong-type image.
// Deterministic. OpenCV's own threads are used inside (cv::setNumThreads).
SiftKeypoints detectRootSift(const cv::Mat& image, const SiftOptions& options);

// x -> normalise(B (x - mean)), B: dims x 128. dims == 128 with an empty basis: the identity (RootSIFT as is).
class DescriptorProjection {
 public:
  DescriptorProjection() = default;  // the identity, 128-d
  DescriptorProjection(std::vector<float> mean, std::vector<float> basis, int dims);
  int dims() const { return dims_; }
  bool isIdentity() const { return basis_.empty(); }
  const std::vector<float>& mean() const { return mean_; }
  const std::vector<float>& basis() const { return basis_; }  // row-major dims x 128
  void project(const float* root_sift, float* out) const;     // out: dims() values, unit norm
  // Projects every row of an N x 128 CV_32F matrix: N * dims() values.
  std::vector<float> projectAll(const cv::Mat& root_sift) const;

 private:
  int dims_ = kSiftSize;
  std::vector<float> mean_;
  std::vector<float> basis_;
};

// PCA of the rows (N x 128 CV_32F RootSIFT): the `dims` leading eigenvectors of their covariance, each signed
// so that its largest component is positive (deterministic). dims == 128 gives the identity. Throws
// btrf::Error when dims is outside [1, 128] or there are fewer rows than 2.
DescriptorProjection learnPcaProjection(const cv::Mat& root_sift, int dims);

}  // namespace btrf
