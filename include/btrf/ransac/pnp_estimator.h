#pragma once
// The RGB-only estimator for preemptive RANSAC: each keypoint has a pixel and one or more predicted scene
// coordinates (one per tree that passed the descriptor-distance filter); a keypoint is an inlier when one of
// its predictions reprojects within the threshold (pixels). Minimal sample: P3P on three predictions, the
// fourth picks among P3P's solutions and must itself reproject within the threshold. Refit:
// cv::solvePnPRefineLM (Levenberg-Marquardt on the reprojection error) on the inliers.
#include <vector>

#include <Eigen/Core>

#include "btrf/geometry/camera.h"
#include "btrf/geometry/pose.h"

namespace btrf {

struct PnpEstimatorOptions {
  double reprojection_threshold_px = 8.0;
  double min_sample_spread_px = 5.0;  // sampled keypoints closer than this in the image are degenerate
  int refine_max_iterations = 10;     // Levenberg-Marquardt iterations per refit
  // A refit uses at most this many inliers (evenly strided): the preemptive rounds refit many hypotheses,
  // and LM's cost grows with the points. 0: all. The facade refines the winner once more on all inliers.
  int max_refit_points = 100;
  void validate() const;
};

class PnpEstimator {
 public:
  using Model = Pose;  // camera_from_world
  static constexpr int kSampleSize = 4;
  static Pose worldFromCamera(const Model& model) { return model.inverse(); }

  // pixels: N keypoints; world_points: every prediction; first: N + 1 offsets, the predictions of keypoint i
  // are world_points[first[i] .. first[i + 1]). Throws btrf::Error on inconsistent sizes.
  PnpEstimator(const std::vector<Eigen::Vector2f>& pixels, const std::vector<Eigen::Vector3f>& world_points,
               const std::vector<int>& first, const CameraModel& camera, const PnpEstimatorOptions& options);

  size_t numSampleable() const { return world_.size(); }
  size_t numData() const { return pixels_.size(); }
  bool solveMinimal(const size_t* sample, Model* model) const;
  bool isInlier(const Model& model, size_t i) const { return residual2(model, i) < threshold2_; }
  bool refit(const std::vector<size_t>& inliers, Model* model) const;

  // Squared reprojection error (px^2) of the best prediction of keypoint i (infinite when every prediction
  // lies behind the camera); `which` gets its index into world_points.
  double residual2(const Model& model, size_t i, int* which = nullptr) const;

 private:
  double pointResidual2(const Model& model, size_t keypoint, size_t prediction) const;

  const std::vector<Eigen::Vector2f>& pixels_;
  const std::vector<Eigen::Vector3f>& world_;
  const std::vector<int>& first_;
  std::vector<int> owner_;  // keypoint of each prediction
  CameraModel camera_;
  PnpEstimatorOptions options_;
  double threshold2_;
};

// camera_from_world minimizing the reprojection error from `camera_from_world` as the start
// (cv::solvePnPRefineLM). Returns false with fewer than 4 points or a non-finite result.
bool refinePnp(const std::vector<Eigen::Vector3d>& world_points, const std::vector<Eigen::Vector2d>& pixels,
               const CameraModel& camera, int max_iterations, Pose* camera_from_world);

// 6x6 covariance of world_from_camera = camera_from_world^-1 in the order x, y, z, rot x, rot y, rot z, a
// perturbation on the world side (as RelocalizationResult::covariance): sigma^2 (J^T J)^-1 with J the
// Jacobian of the reprojection residuals (pixels) and sigma^2 = sum r^2 / (2N - 6).
Eigen::Matrix<double, 6, 6> pnpPoseCovariance(const Pose& camera_from_world,
                                              const std::vector<Eigen::Vector3d>& world_points,
                                              const std::vector<Eigen::Vector2d>& pixels, const CameraModel& camera);

}  // namespace btrf
