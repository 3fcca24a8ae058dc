#include "btrf/forest/view_augmentation.h"

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "btrf/error.h"
#include "btrf/geometry/depth.h"
#include "btrf/util/seed.h"

namespace btrf {

void ViewAugmentationOptions::validate() const {
  if (views < 0 || views > 16) throw Error("augment views must be in [0, 16]");
  if (!(roll_deg >= 0.0 && roll_deg <= 180.0)) throw Error("augment roll must be in [0, 180] degrees");
  if (!(tilt_deg >= 0.0 && tilt_deg <= 45.0)) throw Error("augment tilt must be in [0, 45] degrees");
}

RgbdFrame rotatedView(const RgbdFrame& frame, const Eigen::Matrix3d& camera_from_rotated) {
  const CameraModel& c = frame.camera;
  RgbdFrame out = frame;  // shares the frame's pixels: both images are replaced by new ones below
  out.color = cv::Mat();
  const cv::Size size = frame.color.size();
  cv::Mat map_u(size, CV_32F), map_v(size, CV_32F);
  out.depth = cv::Mat(size, CV_32F, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  for (int v = 0; v < size.height; ++v) {
    float* mu = map_u.ptr<float>(v);
    float* mv = map_v.ptr<float>(v);
    float* d_out = out.depth.ptr<float>(v);
    for (int u = 0; u < size.width; ++u) {
      // The new pixel's ray (z = 1 in the new camera) in the frame's camera.
      const Eigen::Vector3d ray = camera_from_rotated * Eigen::Vector3d((u - c.cx) / c.fx, (v - c.cy) / c.fy, 1.0);
      mu[u] = mv[u] = -1.f;
      if (ray.z() < 1e-3) continue;
      const double su = c.fx * ray.x() / ray.z() + c.cx, sv = c.fy * ray.y() / ray.z() + c.cy;
      mu[u] = static_cast<float>(su);
      mv[u] = static_cast<float>(sv);
      const long iu = std::lround(su), iv = std::lround(sv);
      if (iu < 0 || iv < 0 || iu >= frame.depth.cols || iv >= frame.depth.rows) continue;
      const float z = frame.depth.at<float>(static_cast<int>(iv), static_cast<int>(iu));
      // The point z * ray / ray.z() of the frame's camera is at depth z / ray.z() in the new one.
      if (isValidDepth(z)) d_out[u] = static_cast<float>(z / ray.z());
    }
  }
  cv::remap(frame.color, out.color, map_u, map_v, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0, 0, 0));
  Eigen::Matrix4d rotate = Eigen::Matrix4d::Identity();
  rotate.topLeftCorner<3, 3>() = camera_from_rotated;
  out.world_from_camera = frame.world_from_camera * rotate;
  return out;
}

std::vector<RgbdFrame> withRotatedViews(const std::vector<RgbdFrame>& frames, const ViewAugmentationOptions& options,
                                        uint64_t seed) {
  options.validate();
  if (options.views == 0) return frames;
  std::vector<RgbdFrame> out;
  std::mt19937_64 rng(mixSeed(seed ^ 0xa06e0u));
  std::uniform_real_distribution<double> roll(-options.roll_deg, options.roll_deg),
      tilt(-options.tilt_deg, options.tilt_deg);
  constexpr double kRad = M_PI / 180.0;
  const size_t n = frames.size(), views = static_cast<size_t>(options.views);
  std::vector<Eigen::Matrix3d> rotations(n * views);  // drawn in order: the views do not depend on the threads
  for (size_t i = 0; i < n; ++i) {
    if (frames[i].depth.empty() || !frames[i].has_pose)
      throw Error("view augmentation: frame " + frames[i].name + " needs depth and a pose");
    for (size_t k = 0; k < views; ++k) {
      const double a = roll(rng) * kRad, b = tilt(rng) * kRad, g = tilt(rng) * kRad;
      rotations[i * views + k] = (Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(b, Eigen::Vector3d::UnitX()) *
                                  Eigen::AngleAxisd(g, Eigen::Vector3d::UnitY()))
                                     .toRotationMatrix();
    }
  }
  out = frames;
  out.resize(n * (1 + views));
#pragma omp parallel for schedule(dynamic)
  for (long j = 0; j < static_cast<long>(n * views); ++j) {
    const size_t i = static_cast<size_t>(j) / views, k = static_cast<size_t>(j) % views;
    RgbdFrame view = rotatedView(frames[i], rotations[static_cast<size_t>(j)]);
    view.name = frames[i].name + " (rotated view " + std::to_string(k + 1) + ")";
    out[n + static_cast<size_t>(j)] = std::move(view);
  }
  return out;
}

}  // namespace btrf
