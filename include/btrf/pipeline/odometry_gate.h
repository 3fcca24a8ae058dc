#pragma once
// The odometry gate (the node's gate_mahalanobis and confirm_frames, docs/ros.md): with odometry, a relocalized
// pose moves map -> odom only when it agrees with the map -> odom in use, carried to the image by the odometry:
// the Mahalanobis d^2 of the difference under both poses' covariances at most `mahalanobis` (22.46: chi-square,
// 6 degrees of freedom, 99.9 %). A pose that disagrees is rejected, unless `confirm_frames` consecutive rejected
// poses agree with each other (as map -> odom candidates): a real jump (kidnapped), which is applied.
// ROS-free and not thread-safe (the caller serializes); the first pose, and the first after reset(), is applied.
#include <cstddef>
#include <optional>
#include <vector>

#include "btrf/geometry/pose.h"
#include "btrf/geometry/pose_uncertainty.h"

namespace btrf {

struct OdometryGateOptions {
  double mahalanobis = 22.46;  // d^2 at most; > 0 (0 is "no gate": do not make one)
  int confirm_frames = 3;      // consecutive agreeing rejected poses that make a jump; >= 1
  void validate() const;       // throws btrf::Error naming the parameter (gate_mahalanobis, confirm_frames)
};

class OdometryGate {
 public:
  explicit OdometryGate(OdometryGateOptions options = {});  // validates them

  struct Verdict {
    bool applied = false;  // the pose moves map -> odom (it agreed, or it confirmed a jump)
    bool jump = false;     // applied as confirm_frames consecutive poses that disagreed with the one in use
    double d2 = 0.0;       // against the map -> odom in use (0 for the first pose)
    size_t agreeing = 0;   // rejected: the consecutive rejected poses that agree, this one included
  };
  // map_from_camera with its world-side covariance (in map), odom_from_camera the odometry at the same stamp.
  Verdict check(const Pose& map_from_camera, const Covariance6d& covariance, const Pose& odom_from_camera);
  // The map -> odom in use and the streak are forgotten (an initial pose from the user, a new model).
  void reset();
  const OdometryGateOptions& options() const { return options_; }
  // The map -> odom of the last applied pose (none before the first).
  std::optional<Pose> mapFromOdom() const;

 private:
  struct Candidate {
    Pose map_from_odom;
    Covariance6d covariance;
  };
  OdometryGateOptions options_;
  std::optional<Candidate> applied_;
  std::vector<Candidate> streak_;
};

}  // namespace btrf
