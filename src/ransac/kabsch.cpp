#include "btrf/ransac/kabsch.h"

#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

namespace btrf {

int solveKabsch(const KabschMoments& m, Pose* world_from_camera) {
  if (m.n < 3) return 0;
  const double n = static_cast<double>(m.n);
  const Eigen::Vector3d mean_c = m.sum_camera / n;
  const Eigen::Vector3d mean_w = m.sum_world / n;
  // Scatter of the centred camera points: its eigenvalues are the squared singular values of the centred points.
  const Eigen::Matrix3d scatter = m.sum_camera_camera - n * mean_c * mean_c.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(scatter, Eigen::EigenvaluesOnly);
  const double second = eig.eigenvalues()(1);  // ascending: (1) is the middle one
  if (!(second > 1e-12 * n)) return 0;         // second singular value > 1e-6 * sqrt(n)
  const Eigen::Matrix3d sigma = (m.sum_world_camera - n * mean_w * mean_c.transpose()) / n;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s(2, 2) = -1;
  const Eigen::Matrix3d r = svd.matrixU() * s * svd.matrixV().transpose();
  const Eigen::Vector3d t = mean_w - r * mean_c;
  if (!r.allFinite() || !t.allFinite()) return 0;
  world_from_camera->setIdentity();
  world_from_camera->linear() = r;
  world_from_camera->translation() = t;
  return 1;
}

int solveKabsch(const Eigen::Matrix3Xd& camera_points, const Eigen::Matrix3Xd& world_points, Pose* world_from_camera) {
  const Eigen::Index n = camera_points.cols();
  if (n < 3 || world_points.cols() != n) return 0;
  // Moments about the first point: keeps the second moments small when the points lie far from the origin.
  const Eigen::Vector3d oc = camera_points.col(0), ow = world_points.col(0);
  KabschMoments m;
  for (Eigen::Index i = 0; i < n; ++i) m.add(camera_points.col(i) - oc, world_points.col(i) - ow);
  return solveKabsch(m, oc, ow, world_from_camera);
}

int solveKabsch(const KabschMoments& moments, const Eigen::Vector3d& origin_camera, const Eigen::Vector3d& origin_world,
                Pose* world_from_camera) {
  Pose centred;
  if (solveKabsch(moments, &centred) != 1) return 0;
  // world = R (c - oc) + t + ow  =>  translation t + ow - R oc
  world_from_camera->setIdentity();
  world_from_camera->linear() = centred.linear();
  world_from_camera->translation() = centred.translation() + origin_world - centred.linear() * origin_camera;
  return 1;
}

}  // namespace btrf
