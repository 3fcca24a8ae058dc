#pragma once
// What every pipeline returns for a frame (RGB-D and RGB-only alike), and the steps they all end with: the
// RANSAC outcome and the inlier acceptance.
#include <chrono>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "btrf/geometry/pose.h"
#include "btrf/geometry/pose_uncertainty.h"
#include "btrf/ransac/preemptive_ransac.h"
#include "btrf/util/timing.h"

namespace btrf {

struct StageTimings {
  double prepare_ms = 0.0;     // depth checks, pixel sampling, camera points
  double descriptor_ms = 0.0;  // WHT descriptors of the query pixels (RGB: SIFT)
  double forest_ms = 0.0;      // descent + backtracking
  double ransac_ms = 0.0;      // hypotheses + preemptive rounds
  double refine_ms = 0.0;      // final refinement on all inliers
  double total_ms = 0.0;
  double keypoint_ms = 0.0;  // RGB-D keypoint stage: SIFT, matching and its RANSAC (0 when it did not run)
  double map_ms = 0.0;       // RGB-D refinement against the model's map (0 when it did not run)
  double verify_ms = 0.0;    // RGB-D verifier: the map's agreement with each candidate (0 when it did not run)
  double sift_ms = 0.0;      // RGB-D verifier: the SIFT forest's candidate, SIFT to PnP (0 when it did not run)
};

// A pose the RGB-D verifier weighed (RelocalizationResult::candidates).
struct PoseCandidate {
  std::string source;  // "forest", "keypoints" or "sift", + " refined" when refined against the map
  Pose world_from_camera = Pose::Identity();
  double map_share = 0.0;  // share of the frame the map explains at this pose (MapRefiner::agreement)
  double fine_share = 0.0;  // and within the verifier's fine_m
  double visibility = 0.0;  // the map rendered at the pose: share of the cells where it agrees with the depth
  double seen_through = 0.0;  // and share where the frame sees through the map's surfaces
  int inliers = 0;
  double inlier_ratio = 0.0;
  bool chosen = false;
};

struct RelocalizationResult {
  bool success = false;
  std::string failure_reason;
  Pose world_from_camera = Pose::Identity();
  // 6x6 covariance of the pose, order x, y, z, rot x, rot y, rot z (REP-103), a perturbation on the world
  // side (geometry/pose_uncertainty.h): the calibrated one, from the Gauss-Newton covariance below and the
  // model's PoseCalibration. Identity when there are too few inliers to compute it.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity();
  // sigma^2 (J^T J)^-1 of the final refinement, sigma^2 the residual variance of the inliers: every inlier
  // counted as an independent measurement (what the calibration is fitted from).
  Eigen::Matrix<double, 6, 6> gauss_newton_covariance = Eigen::Matrix<double, 6, 6>::Identity();
  // Scene coordinates (world frame) of the final inliers: for each, the tree prediction nearest the transformed
  // camera point. For display (e.g. a point cloud); empty on failure before RANSAC.
  std::vector<Eigen::Vector3f> inlier_world_points;
  int correspondences = 0;  // query pixels (RGB: keypoints) used
  int inliers = 0;
  double inlier_ratio = 0.0;
  double mean_inlier_error_m = 0.0;
  int hypotheses = 0;
  int64_t leaves_examined = 0;
  // RGB-D models with a keypoint map: the query keypoints matched to it, with a depth, when the keypoint stage ran
  // (-1: it did not run), and whether the pose (and the inlier figures above) came from that stage rather than
  // the forest (then inliers and correspondences count keypoint matches, not pixels).
  int keypoint_matches = -1;
  bool from_keypoints = false;
  // RGB-D models with a map beside them: the query points matched to the map's surfaces in the refinement's last
  // step (-1: it did not run), their RMS point-to-plane distance (mm; -1: did not run), and whether it moved the
  // pose (RgbdRelocalizer::runMapRefinement: the covariance is then the forest's times covariance_scale).
  int map_points = -1;
  double map_residual_mm = -1.0;
  bool map_refined = false;
  // RGB-D models with a map and the verifier on: the share of the frame's points the map explains at the pose
  // given (or at the best candidate of a refused frame; -1: no verifier), and every candidate it weighed.
  double map_share = -1.0;
  std::vector<PoseCandidate> candidates;
  StageTimings timings;
  // A set of models (ModelSet, pipeline/model_set.h): the index and name of the model the pose is in (-1 and
  // empty for a single model, and for a frame no model placed), the pose and covariance in the set's map frame.
  int model = -1;
  std::string model_name;
};

// Copies RANSAC's timings and hypothesis count into *r; false, with RANSAC's failure reason and the total time
// since t_start, when it found no pose.
template <typename Model>
bool takeRansacOutcome(const PreemptiveRansacResult<Model>& ransac, std::chrono::steady_clock::time_point t_start,
                       RelocalizationResult* r) {
  r->timings.ransac_ms = ransac.hypothesis_ms;
  r->timings.refine_ms = ransac.refine_ms;
  r->hypotheses = ransac.hypotheses;
  if (ransac.success) return true;
  r->failure_reason = ransac.failure_reason;
  r->timings.total_ms = msSince(t_start);
  return false;
}

// Sets r->gauss_newton_covariance and r->covariance, calibrated at r->world_from_camera with r->inliers.
void setPoseCovariance(const Covariance6d& gauss_newton, const PoseCalibration& calibration, RelocalizationResult* r);

// The failure of a relocalization with a prior whose RANSAC found no hypothesis within it (ransac/within_prior.h).
inline constexpr const char* kNoHypothesisWithinPrior = "no RANSAC hypothesis within the prior (initialpose)";

// After acceptByInliers, with a prior: a successful pose whose d^2 against it exceeds prior->gate fails, saying so.
void checkPrior(const PosePrior* prior, RelocalizationResult* r);

// The last check: r->inliers at least min_inliers, then r->inlier_ratio at least min_inlier_ratio; sets
// r->success, or the failure reason naming the threshold and its value (ratio_name, inliers_name: what the bars
// are called, e.g. the ROS parameters they come from).
void acceptByInliers(int min_inliers, double min_inlier_ratio, RelocalizationResult* r,
                     const char* ratio_name = "min_inlier_ratio", const char* inliers_name = "min_inliers");

}  // namespace btrf
