#include "btrf/rgb/rgb_forest.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <omp.h>

#include "btrf/error.h"
#include "btrf/forest/backtracking.h"

namespace btrf {
namespace {

float leafDistance2(const float* q, const int8_t* leaf, int dims) {
  constexpr float inv = 1.f / kLeafDescriptorScale;
  float s = 0.f;
  for (int k = 0; k < dims; ++k) {
    const float d = q[k] - inv * static_cast<float>(leaf[k]);
    s += d * d;
  }
  return s;
}

}  // namespace

void RgbTrainingOptions::validate() const {
  if (num_trees < 1 || num_trees > 64) throw Error("num_trees must be in [1, 64]");
  if (max_depth < 1 || max_depth > 64) throw Error("max_depth must be in [1, 64]");
  if (balance_depth < 0) throw Error("balance_depth must be >= 0");
  if (num_features < 1) throw Error("num_features must be >= 1");
  if (min_samples_leaf < 1) throw Error("min_samples_leaf must be >= 1");
  if (!(min_spread_m >= 0.0) || !std::isfinite(min_spread_m)) throw Error("min_spread_m must be >= 0");
  if (descriptor_dims < 1 || descriptor_dims > kSiftSize) throw Error("descriptor_dims must be in [1, 128]");
  if (max_samples_per_tree < 0) throw Error("max_samples_per_tree must be >= 0");
  if (!(max_depth_step > 0.0) || !std::isfinite(max_depth_step)) throw Error("max_depth_step must be positive");
  if (threads < 0) throw Error("threads must be >= 0");
  sift.validate();
  triangulation.validate();
}

void LabelTriangulationOptions::validate() const {
  auto positive = [](double v) { return v > 0.0 && std::isfinite(v); };
  if (neighbours < 0) throw Error("triangulation neighbours must be >= 0");
  if (!(min_baseline_m >= 0.0) || !positive(max_baseline_m) || max_baseline_m < min_baseline_m)
    throw Error("triangulation baselines must satisfy 0 <= min <= max");
  if (!positive(max_view_angle_deg) || max_view_angle_deg > 180.0)
    throw Error("triangulation max_view_angle_deg must be in (0, 180]");
  if (!positive(search_radius_px)) throw Error("triangulation search_radius_px must be positive");
  if (!(max_descriptor_distance > 0.f)) throw Error("triangulation max_descriptor_distance must be positive");
  if (!(ratio > 0.f && ratio <= 1.f)) throw Error("triangulation ratio must be in (0, 1]");
  if (!positive(max_label_disagreement_m)) throw Error("triangulation max_label_disagreement_m must be positive");
  if (!positive(pixel_sigma)) throw Error("triangulation pixel_sigma must be positive");
  if (!positive(depth_sigma_fraction)) throw Error("triangulation depth_sigma_fraction must be positive");
  if (!positive(outlier_px)) throw Error("triangulation outlier_px must be positive");
  if (!positive(max_shift_m)) throw Error("triangulation max_shift_m must be positive");
}

void RgbPredictionOptions::validate() const {
  if (max_leaves < 1) throw Error("max_leaves must be at least 1");
  if (!(max_descriptor_distance > 0.f)) throw Error("max_descriptor_distance must be positive");
  if (threads < 0) throw Error("threads must be >= 0");
}

RgbForest::RgbForest(std::vector<RgbTree> trees, RgbTrainingOptions options, CameraModel camera,
                     DescriptorProjection projection)
    : trees_(std::move(trees)), options_(std::move(options)), camera_(camera), projection_(std::move(projection)) {
  for (const RgbTree& t : trees_) {
    if (t.nodes.empty() || t.descriptors.size() != t.leaves.size() * static_cast<size_t>(dims()))
      throw Error("RgbForest: a tree without nodes or with leaf descriptors of the wrong size");
  }
}

int RgbForest::predictTree(const RgbTree& tree, const float* q, int max_leaves, RgbPrediction* out) const {
  const int dims = this->dims();
  const BacktrackResult r = backtrack(
      tree.nodes.data(), {max_leaves, std::numeric_limits<float>::infinity()},
      [q](const RgbNode& node) { return q[node.dim]; },
      [&](int32_t leaf) { return leafDistance2(q, tree.descriptors.data() + static_cast<size_t>(leaf) * dims, dims); });
  out->leaf = r.leaf;
  out->point = tree.leaves[r.leaf].position;
  out->distance = std::sqrt(r.distance);
  return r.examined;
}

int64_t RgbForest::predict(const std::vector<float>& descriptors, const RgbPredictionOptions& options,
                           std::vector<RgbPrediction>* out) const {
  options.validate();
  if (trees_.empty()) throw Error("the RGB forest has no trees");
  if (descriptors.size() % static_cast<size_t>(dims()) != 0)
    throw Error("descriptors must hold a multiple of the model's descriptor size");
  const size_t n = descriptors.size() / dims();
  const size_t t_count = trees_.size();
  out->assign(n * t_count, RgbPrediction{});
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  int64_t examined = 0;
#pragma omp parallel for schedule(dynamic, 32) num_threads(threads) reduction(+ : examined) if (n >= 64)
  for (long i = 0; i < static_cast<long>(n); ++i) {
    for (size_t t = 0; t < t_count; ++t)
      examined += predictTree(trees_[t], descriptors.data() + static_cast<size_t>(i) * dims(), options.max_leaves,
                              &(*out)[i * t_count + t]);
  }
  return examined;
}

void RgbForest::setPointMap(RgbPointMap map) {
  if (!map.empty() && (map.dims != dims() || map.descriptors.size() != map.size() * static_cast<size_t>(dims())))
    throw Error("RgbForest: point map descriptors of the wrong size");
  point_map_ = std::move(map);
}

void RgbSampleSet::append(const RgbSampleSet& other) {
  if (!other.root_sift.empty()) {
    if (root_sift.empty())
      root_sift = other.root_sift.clone();
    else
      cv::vconcat(root_sift, other.root_sift, root_sift);
  }
  const bool pixels_known = pixels.size() == world.size() && other.pixels.size() == other.world.size();
  world.insert(world.end(), other.world.begin(), other.world.end());
  if (pixels_known)
    pixels.insert(pixels.end(), other.pixels.begin(), other.pixels.end());
  else
    pixels.clear();
  frames += other.frames;
  keypoints += other.keypoints;
}

bool keypointCameraPoint(const Eigen::Vector2f& pixel, const cv::Mat& depth_m, const CameraModel& color_camera,
                         const CameraModel& depth_camera, double max_depth_step, Eigen::Vector3d* p_camera) {
  const double xn = (pixel.x() - color_camera.cx) / color_camera.fx;
  const double yn = (pixel.y() - color_camera.cy) / color_camera.fy;
  const double uf = depth_camera.fx * xn + depth_camera.cx, vf = depth_camera.fy * yn + depth_camera.cy;
  // lround(x) lies in [1, n - 2] exactly when x lies in [0.5, n - 1.5) (NaN fails too).
  if (!(uf >= 0.5 && vf >= 0.5 && uf < depth_m.cols - 1.5 && vf < depth_m.rows - 1.5)) return false;
  const int ud = static_cast<int>(std::lround(uf)), vd = static_cast<int>(std::lround(vf));
  const float d = depth_m.at<float>(vd, ud);
  if (!(d > 0.f) || !std::isfinite(d)) return false;
  for (int dv = -1; dv <= 1; ++dv)
    for (int du = -1; du <= 1; ++du) {
      const float e = depth_m.at<float>(vd + dv, ud + du);
      if (!(e > 0.f) || !std::isfinite(e) || std::fabs(e - d) > max_depth_step * d) return false;
    }
  *p_camera = Eigen::Vector3d(xn * d, yn * d, d);
  return true;
}

RgbSampleSet rgbSamplesFromRgbd(const cv::Mat& color, const cv::Mat& depth_m, const CameraModel& color_camera,
                                const CameraModel& depth_camera, const Eigen::Matrix4d& world_from_camera,
                                const RgbTrainingOptions& options) {
  if (depth_m.empty() || depth_m.type() != CV_32FC1) throw Error("RGB training labels need a CV_32FC1 depth image");
  const SiftKeypoints kp = detectRootSift(color, options.sift);
  RgbSampleSet out;
  out.frames = 1;
  out.keypoints = static_cast<int64_t>(kp.pixels.size());
  out.root_sift.create(static_cast<int>(kp.pixels.size()), kSiftSize, CV_32F);
  const Eigen::Matrix3d r = world_from_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = world_from_camera.topRightCorner<3, 1>();
  int kept = 0;
  for (size_t i = 0; i < kp.pixels.size(); ++i) {
    Eigen::Vector3d p_camera;
    if (!keypointCameraPoint(kp.pixels[i], depth_m, color_camera, depth_camera, options.max_depth_step, &p_camera))
      continue;
    out.world.push_back((r * p_camera + t).cast<float>());
    out.pixels.push_back(kp.pixels[i]);
    kp.root_sift.row(static_cast<int>(i)).copyTo(out.root_sift.row(kept));
    ++kept;
  }
  out.root_sift = out.root_sift.rowRange(0, kept).clone();
  return out;
}

}  // namespace btrf
