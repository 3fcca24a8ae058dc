#pragma once
// Minimal absolute pose from three 2D-3D correspondences (P3P) through cv::solveP3P (Gao et al. 2003).
#include <array>
#include <vector>

#include <Eigen/Core>

#include "btrf/geometry/camera.h"
#include "btrf/geometry/pose.h"

namespace btrf {

// Every camera_from_world pose that maps the three world points onto the three pixels (at most 4).
// Returns the number of solutions: 0 for a degenerate sample (world points collinear or coincident,
// closer than 1e-6 m to a line; two pixels closer than 1e-3 px; a non-finite value), else what
// cv::solveP3P finds. Solutions with a point behind the camera are dropped.
int solveP3P(const std::array<Eigen::Vector3d, 3>& world_points, const std::array<Eigen::Vector2d, 3>& pixels,
             const CameraModel& camera, std::vector<Pose>* camera_from_world);

}  // namespace btrf
