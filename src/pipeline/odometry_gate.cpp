#include "btrf/pipeline/odometry_gate.h"

#include <cmath>

#include "btrf/error.h"

namespace btrf {

void OdometryGateOptions::validate() const {
  if (!(std::isfinite(mahalanobis) && mahalanobis > 0.0))
    throw Error("gate_mahalanobis must be a positive number (0 turns the gate off)");
  if (confirm_frames < 1) throw Error("confirm_frames must be >= 1");
}

OdometryGate::OdometryGate(OdometryGateOptions options) : options_(options) { options_.validate(); }

OdometryGate::Verdict OdometryGate::check(const Pose& map_from_camera, const Covariance6d& covariance,
                                          const Pose& odom_from_camera) {
  const Candidate candidate{map_from_camera * odom_from_camera.inverse(), covariance};
  // d^2 of the candidate's camera pose against the one `a` predicts through odometry. A world-side perturbation of
  // a pose in map is one of its map -> odom too, so both covariances apply as they are.
  const auto d2 = [&](const Candidate& a) {
    const Pose predicted = a.map_from_odom * odom_from_camera;
    return poseNees(predicted, a.covariance + candidate.covariance, map_from_camera.matrix()).full;
  };
  Verdict v;
  v.d2 = applied_ ? d2(*applied_) : 0.0;
  if (!applied_ || v.d2 <= options_.mahalanobis) {
    applied_ = candidate;
    streak_.clear();
    v.applied = true;
    return v;
  }
  if (!streak_.empty() && d2(streak_.back()) > options_.mahalanobis) streak_.clear();
  streak_.push_back(candidate);
  v.agreeing = streak_.size();
  if (static_cast<int>(streak_.size()) >= options_.confirm_frames) {
    applied_ = candidate;
    streak_.clear();
    v.applied = true;
    v.jump = true;
  }
  return v;
}

void OdometryGate::reset() {
  applied_.reset();
  streak_.clear();
}

std::optional<Pose> OdometryGate::mapFromOdom() const {
  if (!applied_) return std::nullopt;
  return applied_->map_from_odom;
}

}  // namespace btrf
