#include "btrf/ransac/kabsch.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace btrf {

int solveKabsch(const Eigen::Matrix3Xd& camera_points, const Eigen::Matrix3Xd& world_points, Pose* world_from_camera) {
  const Eigen::Index n = camera_points.cols();
  if (n < 3 || world_points.cols() != n) return 0;
  const Eigen::Matrix3Xd centred = camera_points.colwise() - camera_points.rowwise().mean();
  const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3Xd>(centred).singularValues();
  if (!(sv(1) > 1e-6 * std::sqrt(static_cast<double>(n)))) return 0;
  const Eigen::Matrix4d m = Eigen::umeyama(camera_points, world_points, false);
  if (!m.allFinite()) return 0;
  world_from_camera->matrix() = m;
  return 1;
}

}  // namespace btrf
