#pragma once
// The facade: an RGB-D frame in, a camera pose with its quality out.
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "btrf/forest/forest.h"
#include "btrf/frame.h"
#include "btrf/geometry/pose.h"
#include "btrf/ransac/kabsch_estimator.h"
#include "btrf/ransac/preemptive_ransac.h"

namespace btrf {

struct RelocalizerOptions {
  int num_pixels = 5000;         // query pixels with valid depth per frame
  PredictionOptions prediction;  // N_max etc.; offset_scale is set from the frame's focal length
  PreemptiveRansacOptions ransac;
  KabschEstimatorOptions kabsch;
  // After RANSAC (inlier threshold kabsch.inlier_threshold_m), the pose is refined again on the inliers within
  // each of these tighter thresholds in turn (metres; empty: no extra stage).
  std::vector<double> refine_thresholds_m;
  int min_inliers = 30;  // fewer final inliers is a failure
  // Inliers / query pixels below this is a failure. Correct poses had at least 30 % on redkitchen and 12 % on
  // the synthetic fixture scene; the fixture model's only wrong pose over 25 cm, 4.4 % (README, Reliability).
  double min_inlier_ratio = 0.08;
  uint64_t seed = 7;  // pixel sampling (the same frame gives the same pose)
  int threads = 0;    // 0: all; applies to prediction and RANSAC
  void validate() const;
};

struct StageTimings {
  double prepare_ms = 0.0;     // depth checks, pixel sampling, camera points
  double descriptor_ms = 0.0;  // WHT descriptors of the query pixels
  double forest_ms = 0.0;      // descent + backtracking
  double ransac_ms = 0.0;      // hypotheses + preemptive rounds
  double refine_ms = 0.0;      // final refinement on all inliers
  double total_ms = 0.0;
};

struct RelocalizationResult {
  bool success = false;
  std::string failure_reason;
  Pose world_from_camera = Pose::Identity();
  // 6x6 covariance of the pose, order x, y, z, rot x, rot y, rot z (REP-103), a perturbation on the world
  // side: sigma^2 (J^T J)^-1 from the final Kabsch refinement, sigma^2 the residual variance of the inliers.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity();
  // Scene coordinates (world frame) of the final inliers: for each, the tree prediction nearest the transformed
  // camera point. For display (e.g. a point cloud); empty on failure before RANSAC.
  std::vector<Eigen::Vector3f> inlier_world_points;
  int correspondences = 0;  // query pixels used
  int inliers = 0;
  double inlier_ratio = 0.0;
  double mean_inlier_error_m = 0.0;
  int hypotheses = 0;
  int64_t leaves_examined = 0;
  StageTimings timings;
};

class Relocalizer {
 public:
  Relocalizer(std::shared_ptr<const Forest> forest, const RelocalizerOptions& options);
  // Never throws on bad data: an invalid frame (wrong types, mismatched sizes, no valid depth) is a failure
  // with its reason.
  RelocalizationResult relocalize(const RgbdFrame& frame) const;
  const RelocalizerOptions& options() const { return options_; }
  const Forest& forest() const { return *forest_; }

 private:
  std::shared_ptr<const Forest> forest_;
  RelocalizerOptions options_;
};

// Steps both pipelines (Relocalizer, RgbRelocalizer) end with.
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
  r->timings.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_start).count();
  return false;
}
// The last check: r->inliers at least min_inliers, then r->inlier_ratio at least min_inlier_ratio; sets
// r->success, or the failure reason naming the threshold.
void acceptByInliers(int min_inliers, double min_inlier_ratio, RelocalizationResult* r);

// Covariance of a world_from_camera pose fitted to point pairs (see RelocalizationResult::covariance).
Eigen::Matrix<double, 6, 6> rigidPoseCovariance(const Pose& world_from_camera, const Eigen::Matrix3Xd& camera_points,
                                                const Eigen::Matrix3Xd& world_points);

}  // namespace btrf
