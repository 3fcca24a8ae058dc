#include "btrf/dataset/trajectory.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "btrf/error.h"
#include "readers.h"

namespace btrf {

Trajectory::Trajectory(std::vector<TimedPose> poses) : poses_(std::move(poses)) {
  for (const TimedPose& p : poses_)
    if (!std::isfinite(p.timestamp) || !p.world_from_camera.allFinite())
      throw Error("trajectory: non-finite timestamp or pose");
  std::stable_sort(poses_.begin(), poses_.end(),
                   [](const TimedPose& a, const TimedPose& b) { return a.timestamp < b.timestamp; });
}

std::optional<Eigen::Matrix4d> Trajectory::at(double t, double max_gap_s, Status* status) const {
  if (poses_.empty()) {
    *status = Status::Empty;
    return std::nullopt;
  }
  const auto after = std::lower_bound(poses_.begin(), poses_.end(), t,
                                      [](const TimedPose& p, double value) { return p.timestamp < value; });
  if (after != poses_.end() && after->timestamp == t) {
    *status = Status::Ok;
    return after->world_from_camera;
  }
  if (after == poses_.begin() || after == poses_.end()) {
    *status = Status::Extrapolated;
    return std::nullopt;
  }
  const TimedPose& a = *(after - 1);
  const TimedPose& b = *after;
  if (b.timestamp - a.timestamp > max_gap_s) {
    *status = Status::Gap;
    return std::nullopt;
  }
  const double s = (t - a.timestamp) / (b.timestamp - a.timestamp);
  const Eigen::Quaterniond qa(Eigen::Matrix3d(a.world_from_camera.topLeftCorner<3, 3>()));
  const Eigen::Quaterniond qb(Eigen::Matrix3d(b.world_from_camera.topLeftCorner<3, 3>()));
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = qa.normalized().slerp(s, qb.normalized()).toRotationMatrix();
  m.topRightCorner<3, 1>() =
      (1.0 - s) * a.world_from_camera.topRightCorner<3, 1>() + s * b.world_from_camera.topRightCorner<3, 1>();
  *status = Status::Ok;
  return m;
}

Trajectory readTumTrajectory(const std::string& path) {
  using namespace dataset_detail;
  const std::vector<std::string> lines = readLines(path);
  std::vector<TimedPose> poses;
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = static_cast<int>(i) + 1;
    const std::vector<std::string> tokens = splitTokens(stripComment(lines[i]));
    if (tokens.empty()) continue;
    if (tokens.size() != 8) {
      throw lineError(path, line,
                      "expected 8 fields (timestamp tx ty tz qx qy qz qw), found " + std::to_string(tokens.size()));
    }
    double v[8];
    for (int k = 0; k < 8; ++k) v[k] = parseNumber(tokens[k], path, line);
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    const double norm = q.norm();
    if (!std::isfinite(v[0]) || !std::isfinite(norm) || norm < 1e-6 || !Eigen::Vector3d(v[1], v[2], v[3]).allFinite()) {
      throw lineError(path, line, "pose must be finite with a non-zero quaternion");
    }
    TimedPose pose;
    pose.timestamp = v[0];
    pose.world_from_camera.topLeftCorner<3, 3>() = q.normalized().toRotationMatrix();
    pose.world_from_camera.topRightCorner<3, 1>() = Eigen::Vector3d(v[1], v[2], v[3]);
    poses.push_back(pose);
  }
  return Trajectory(std::move(poses));
}

}  // namespace btrf
