#include "btrf/geometry/pose.h"

#include <algorithm>
#include <cmath>

#include <Eigen/SVD>

namespace btrf {

Eigen::Matrix3d projectToSO3(const Eigen::Matrix3d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) d(2, 2) = -1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Pose poseFromMatrix(const Eigen::Matrix4d& m) {
  Pose p = Pose::Identity();
  p.linear() = projectToSO3(m.topLeftCorner<3, 3>());
  p.translation() = m.topRightCorner<3, 1>();
  return p;
}

PoseError poseError(const Eigen::Matrix4d& estimate, const Eigen::Matrix4d& truth) {
  PoseError e;
  e.translation_m = (estimate.topRightCorner<3, 1>() - truth.topRightCorner<3, 1>()).norm();
  const Eigen::Matrix3d r =
      projectToSO3(estimate.topLeftCorner<3, 3>()).transpose() * projectToSO3(truth.topLeftCorner<3, 3>());
  const double c = std::clamp((r.trace() - 1.0) / 2.0, -1.0, 1.0);
  e.rotation_deg = std::acos(c) * 180.0 / M_PI;
  return e;
}

}  // namespace btrf
