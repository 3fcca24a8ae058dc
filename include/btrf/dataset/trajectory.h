#pragma once
// A camera trajectory (timestamped world_from_camera poses) and its pose at any time, interpolated between the
// two samples around it: translation linearly, rotation by slerp. For ground truth that is not sampled at the
// image stamps: a TUM groundtruth.txt (its motion-capture clock), a SLAM's poses.
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace btrf {

struct TimedPose {
  double timestamp = 0.0;  // seconds
  Eigen::Matrix4d world_from_camera = Eigen::Matrix4d::Identity();
};

class Trajectory {
 public:
  enum class Status { Ok, Empty, Extrapolated, Gap };

  Trajectory() = default;
  // Sorts by timestamp (stable). Throws btrf::Error for a non-finite timestamp or pose.
  explicit Trajectory(std::vector<TimedPose> poses);

  // The pose at t: a sample's own pose when t is its timestamp, else interpolated between the samples before and
  // after t. Empty with *status Extrapolated before the first or after the last sample, Gap when the two
  // samples are more than max_gap_s apart.
  std::optional<Eigen::Matrix4d> at(double t, double max_gap_s, Status* status) const;

  const std::vector<TimedPose>& poses() const { return poses_; }
  bool empty() const { return poses_.empty(); }

 private:
  std::vector<TimedPose> poses_;
};

// TUM RGB-D groundtruth.txt: "timestamp tx ty tz qx qy qz qw" per line (world_from_camera; '#' comments; the
// quaternion normalized). Throws btrf::Error naming the file and the line for a malformed line.
Trajectory readTumTrajectory(const std::string& path);

}  // namespace btrf
