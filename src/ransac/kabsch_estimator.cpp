#include "btrf/ransac/kabsch_estimator.h"

#include <cmath>

#include "btrf/error.h"
#include "btrf/ransac/kabsch.h"

namespace btrf {

void KabschEstimatorOptions::validate() const {
  if (!(inlier_threshold_m > 0.0) || !std::isfinite(inlier_threshold_m))
    throw Error("inlier_threshold_m must be positive");
  if (!(rigidity_tolerance_m > 0.0)) throw Error("rigidity_tolerance_m must be positive");
  if (!(min_sample_spread_m >= 0.0)) throw Error("min_sample_spread_m must be >= 0");
}

KabschEstimator::KabschEstimator(const std::vector<Eigen::Vector3f>& camera_points,
                                 const std::vector<Eigen::Vector3f>& world_points, int per_pixel,
                                 const KabschEstimatorOptions& options)
    : camera_(camera_points), world_(world_points), per_pixel_(per_pixel), options_(options) {
  options_.validate();
  if (per_pixel < 1 || world_points.size() != camera_points.size() * static_cast<size_t>(per_pixel))
    throw Error("KabschEstimator: world_points must hold per_pixel predictions for every camera point");
  threshold2_ = static_cast<float>(options_.inlier_threshold_m * options_.inlier_threshold_m);
}

bool KabschEstimator::solveMinimal(const size_t* sample, Model* model) const {
  Eigen::Matrix3Xd c(3, 3), w(3, 3);
  for (int k = 0; k < 3; ++k) {
    c.col(k) = camera_[sample[k] / per_pixel_].cast<double>();
    w.col(k) = world_[sample[k]].cast<double>();
  }
  for (int a = 0; a < 3; ++a) {
    for (int b = a + 1; b < 3; ++b) {
      const double dc = (c.col(a) - c.col(b)).norm();
      if (dc < options_.min_sample_spread_m) return false;  // also rejects the same pixel twice
      if (std::fabs(dc - (w.col(a) - w.col(b)).norm()) > options_.rigidity_tolerance_m) return false;
    }
  }
  return solveKabsch(c, w, model) == 1;
}

float KabschEstimator::residual2(const Model& model, size_t i, int* which) const {
  const Eigen::Matrix3f r = model.linear().cast<float>();
  const Eigen::Vector3f t = model.translation().cast<float>();
  const Eigen::Vector3f p = r * camera_[i] + t;
  float best = std::numeric_limits<float>::infinity();
  const Eigen::Vector3f* w = world_.data() + i * per_pixel_;
  for (int k = 0; k < per_pixel_; ++k) {
    const float d = (p - w[k]).squaredNorm();
    if (d < best) {
      best = d;
      if (which) *which = k;
    }
  }
  return best;
}

bool KabschEstimator::refit(const std::vector<size_t>& inliers, Model* model) const {
  if (inliers.size() < 3) return false;
  Eigen::Matrix3Xd c(3, inliers.size()), w(3, inliers.size());
  for (size_t k = 0; k < inliers.size(); ++k) {
    int which = 0;
    residual2(*model, inliers[k], &which);
    c.col(k) = camera_[inliers[k]].cast<double>();
    w.col(k) = world_[inliers[k] * per_pixel_ + which].cast<double>();
  }
  Pose refined;
  if (solveKabsch(c, w, &refined) != 1) return false;
  *model = refined;
  return true;
}

}  // namespace btrf
