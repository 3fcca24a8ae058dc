#pragma once
// How far to trust a pose: the calibrated covariance of a relocalization, the normalized estimation error
// squared (NEES) that checks it against ground truth, and the fit of the calibration from held-out frames.
//
// Two representations of a 6x6 pose covariance, both in the order x, y, z, rot x, rot y, rot z:
//   world side: a perturbation of the whole pose, x -> x + dt + dtheta x x (the core's, RelocalizationResult);
//   position:   the camera position c and the rotation about the world's fixed axes (what ROS publishes):
//               c moves by dt + dtheta x c, so cov_position = A cov_world A^T, A = [I, -[c]x; 0, I].
//
// The calibrated model (docs/method.md, "Pose covariance"): the Gauss-Newton covariance of the refinement,
// sigma^2 (J^T J)^-1, treats every inlier as an independent measurement; their errors are not independent
// (leaf biases, registration, ground truth), so it is ~10x too confident in sigma. Calibrated:
//   cov_position = k A cov_gn A^T + diag(f_t^2, f_t^2, f_t^2, f_r^2, f_r^2, f_r^2),
//   k = max(1, inliers / effective_inliers)
// i.e. the inliers count as effective_inliers independent ones, plus a floor f_t (metres) on the position and
// f_r on the rotation. btrf_train fits the three numbers by cross-validation on its training frames
// (pipeline/calibration.h) and stores them in the model file.
#include <vector>

#include <Eigen/Core>

#include "btrf/geometry/pose.h"

namespace btrf {

using Covariance6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// Chi-square quantiles for the NEES checks.
constexpr double kChi2Median3 = 2.36597;  // 3 degrees of freedom: position or rotation alone
constexpr double kChi2Median6 = 5.34812;  // 6: the whole pose
constexpr double kChi2Of95Pct6 = 12.5916;

// World side -> position representation (see above), and back.
Covariance6d covarianceForPosition(const Covariance6d& world_side, const Eigen::Vector3d& position);
Covariance6d worldSideFromPosition(const Covariance6d& position_side, const Eigen::Vector3d& position);

struct PoseCalibration {
  double effective_inliers = 0.0;  // 0: no inflation (k = 1)
  double floor_translation_m = 0.0;
  double floor_rotation_deg = 0.0;
  // What it was fitted on: held-out frames with a pose (0: not fitted, a default), and the figures of the fit
  // on them (median position NEES, % of poses inside their 95 % ellipsoid).
  int fitted_poses = 0;
  double fitted_median_position_nees = 0.0;
  double fitted_inside_95_pct = 0.0;
  // The 5th percentile of the inlier ratio of the held-out poses within 5 cm / 5 deg (0: not fitted). The RGB-D
  // pipeline accepts no pose whose inlier ratio is below min_inlier_ratio_cv_factor times this (rgbd_options.h).
  double fitted_inlier_ratio_p5 = 0.0;
  // The 5th percentile of the inlier count of the same poses (0: not fitted). The RGB-only pipeline accepts no pose
  // with fewer inliers than rgb_min_inliers_cv_factor times this (rgb_options.h).
  double fitted_inliers_p5 = 0.0;

  // The covariance as computed (Gauss-Newton), nothing added: for fitting and for the tests.
  static PoseCalibration none() { return PoseCalibration{}; }
  // What a model without a fitted calibration uses (files of format 2 and older, forests trained live): the fit
  // on 7-Scenes redkitchen train.txt by btrf_train's cross-validation (docs/method.md).
  static PoseCalibration defaultFit();
  // The same for RGB-only models (format 1 files, btrf_train --mode rgb --calibration-folds 0): the fit of
  // btrf_train --mode rgb's cross-validation (5 folds, runs of 48) on redkitchen train.txt (colour intrinsics 525).
  static PoseCalibration defaultRgbFit();
  // Throws btrf::Error on a negative or non-finite number.
  void validate() const;
};

// The calibrated world-side covariance of a pose with camera position `position`, from the Gauss-Newton
// covariance of `inliers` inliers.
Covariance6d calibratedCovariance(const Covariance6d& gauss_newton, int inliers, const Eigen::Vector3d& position,
                                  const PoseCalibration& calibration);

// The error of an estimate in the position representation: (c_true - c_est, theta) with
// R_true = exp([theta]x) R_est; both rotations projected onto SO(3) first.
Vector6d poseErrorVector(const Pose& estimate, const Eigen::Matrix4d& truth);

struct PoseNees {
  double full = 0.0;      // 6 degrees of freedom: median 5.35 and 95 % under 12.59 when calibrated
  double position = 0.0;  // 3: median 2.37
  double rotation = 0.0;  // 3: median 2.37
  bool inside95() const { return full <= kChi2Of95Pct6; }
};
// NEES of an estimate with its world-side covariance against the truth (a singular covariance gives infinity).
PoseNees poseNees(const Pose& estimate, const Covariance6d& world_side, const Eigen::Matrix4d& truth);

// A pose the caller believes, with its world-side covariance (ROS: initialpose): a relocalization whose d^2 against
// it, under both covariances, exceeds `gate` is refused (pipeline/result.h, checkPrior), and RGB-D RANSAC draws
// no hypothesis outside it.
struct PosePrior {
  Pose world_from_camera = Pose::Identity();
  Covariance6d covariance = Covariance6d::Identity();
  double gate = 22.46;  // chi-square 6 dof, 99.9 %
};
// d^2 of `pose` with covariance `pose_covariance` (world side; zero for a hypothesis) against the prior.
double priorDistance2(const PosePrior& prior, const Pose& pose, const Covariance6d& pose_covariance);

// One held-out relocalization for the fit: the Gauss-Newton covariance, the inlier count, the estimate, the truth.
struct CalibrationSample {
  Covariance6d gauss_newton;
  int inliers = 0;
  Pose estimate = Pose::Identity();
  Eigen::Matrix4d truth = Eigen::Matrix4d::Identity();
};

// The calibration whose NEES best matches its chi-square distribution on the samples: the medians of the 6-dof,
// position and rotation NEES against theirs, and the share inside the 95 % ellipsoid against 95 %, over a grid
// of effective_inliers and floor_rotation_deg (floor_translation_m stays 0: see the .cpp). Throws btrf::Error
// with fewer than 5 samples.
PoseCalibration fitPoseCalibration(const std::vector<CalibrationSample>& samples);

}  // namespace btrf
