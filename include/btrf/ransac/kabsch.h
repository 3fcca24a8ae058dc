#pragma once
// Minimal and over-determined rigid alignment (Kabsch 1976) through Eigen::umeyama without scale.
#include <Eigen/Core>

#include "btrf/geometry/pose.h"

namespace btrf {

// world_from_camera minimizing sum ||world_from_camera * camera_i - world_i||^2. Returns the number of
// solutions: 0 when there are fewer than 3 pairs, the sizes differ, or the camera points are degenerate
// (collinear or coincident: second singular value of the centred points below 1e-6 m), else 1.
int solveKabsch(const Eigen::Matrix3Xd& camera_points, const Eigen::Matrix3Xd& world_points, Pose* world_from_camera);

}  // namespace btrf
