#pragma once
// Rigid transforms named after their frames (world_from_camera maps camera points to world points).
#include <Eigen/Geometry>

namespace btrf {

using Pose = Eigen::Isometry3d;

// Nearest rotation (Frobenius) to a 3x3 matrix, via SVD with det = +1. 7-Scenes ground-truth
// rotations are slightly non-orthonormal (det 0.9995..0.9998): compare rotations after this.
Eigen::Matrix3d projectToSO3(const Eigen::Matrix3d& m);

// A 4x4 matrix (possibly non-orthonormal) as a rigid pose: rotation projected onto SO(3).
Pose poseFromMatrix(const Eigen::Matrix4d& m);

struct PoseError {
  double translation_m = 0.0;
  double rotation_deg = 0.0;
};

// Error between an estimate and the ground truth, both world_from_camera: camera-centre distance
// and the angle of R_est^T R_gt, both rotations projected onto SO(3) first.
PoseError poseError(const Eigen::Matrix4d& estimate, const Eigen::Matrix4d& truth);

}  // namespace btrf
