#include "btrf/pipeline/result.h"

#include <cstdio>
#include <string>

namespace btrf {

void setPoseCovariance(const Covariance6d& gauss_newton, const PoseCalibration& calibration, RelocalizationResult* r) {
  r->gauss_newton_covariance = gauss_newton;
  r->covariance = calibratedCovariance(gauss_newton, r->inliers, r->world_from_camera.translation(), calibration);
}

void checkPrior(const PosePrior* prior, RelocalizationResult* r) {
  if (!prior || !r->success) return;
  const double d2 = priorDistance2(*prior, r->world_from_camera, r->covariance);
  if (d2 <= prior->gate) return;
  r->success = false;
  char why[160];
  std::snprintf(why, sizeof why, "outside the prior (initialpose): Mahalanobis d^2 %.1f > %.2f", d2, prior->gate);
  r->failure_reason = why;
}

void acceptByInliers(int min_inliers, double min_inlier_ratio, RelocalizationResult* r, const char* ratio_name,
                     const char* inliers_name) {
  if (r->inliers < min_inliers) {
    r->failure_reason = "too few inliers (" + std::to_string(r->inliers) + " < " + inliers_name + " " +
                        std::to_string(min_inliers) + ")";
    return;
  }
  if (r->inlier_ratio < min_inlier_ratio) {
    r->failure_reason = "inlier ratio " + std::to_string(r->inlier_ratio) + " below " + ratio_name + " (" +
                        std::to_string(min_inlier_ratio) + ")";
    return;
  }
  r->success = true;
}

}  // namespace btrf
