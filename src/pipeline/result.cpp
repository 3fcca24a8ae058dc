#include "btrf/pipeline/result.h"

namespace btrf {

void setPoseCovariance(const Covariance6d& gauss_newton, const PoseCalibration& calibration, RelocalizationResult* r) {
  r->gauss_newton_covariance = gauss_newton;
  r->covariance = calibratedCovariance(gauss_newton, r->inliers, r->world_from_camera.translation(), calibration);
}

void acceptByInliers(int min_inliers, double min_inlier_ratio, RelocalizationResult* r) {
  if (r->inliers < min_inliers) {
    r->failure_reason =
        "too few inliers (" + std::to_string(r->inliers) + " < min_inliers " + std::to_string(min_inliers) + ")";
    return;
  }
  if (r->inlier_ratio < min_inlier_ratio) {
    r->failure_reason = "inlier ratio " + std::to_string(r->inlier_ratio) + " below min_inlier_ratio";
    return;
  }
  r->success = true;
}

}  // namespace btrf
