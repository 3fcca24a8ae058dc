#pragma once
// Minimal and over-determined rigid alignment (Kabsch 1976, in Umeyama's form without scale).
#include <cstdint>

#include <Eigen/Core>

#include "btrf/geometry/pose.h"

namespace btrf {

// First and second moments of point pairs: all that the alignment needs, accumulated in one pass.
struct KabschMoments {
  int64_t n = 0;
  Eigen::Vector3d sum_camera = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum_world = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum_camera_camera = Eigen::Matrix3d::Zero();  // sum c c^T
  Eigen::Matrix3d sum_world_camera = Eigen::Matrix3d::Zero();   // sum w c^T
  void add(const Eigen::Vector3d& camera, const Eigen::Vector3d& world) {
    ++n;
    sum_camera += camera;
    sum_world += world;
    sum_camera_camera.noalias() += camera * camera.transpose();
    sum_world_camera.noalias() += world * camera.transpose();
  }
};

// world_from_camera minimizing sum ||world_from_camera * camera_i - world_i||^2. Returns the number of
// solutions: 0 when there are fewer than 3 pairs, the sizes differ, or the camera points are degenerate
// (collinear or coincident: second singular value of the centred points below 1e-6 m * sqrt(n)), else 1.
int solveKabsch(const KabschMoments& moments, Pose* world_from_camera);
// The same for moments of the pairs taken about two origins (camera_i - origin_camera, world_i - origin_world,
// which keeps the second moments small when the points lie far from 0): the pose of the original points.
int solveKabsch(const KabschMoments& moments, const Eigen::Vector3d& origin_camera, const Eigen::Vector3d& origin_world,
                Pose* world_from_camera);
int solveKabsch(const Eigen::Matrix3Xd& camera_points, const Eigen::Matrix3Xd& world_points, Pose* world_from_camera);

}  // namespace btrf
