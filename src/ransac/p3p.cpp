#include "btrf/ransac/p3p.h"

#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

namespace btrf {

int solveP3P(const std::array<Eigen::Vector3d, 3>& world_points, const std::array<Eigen::Vector2d, 3>& pixels,
             const CameraModel& camera, std::vector<Pose>* camera_from_world) {
  camera_from_world->clear();
  for (int k = 0; k < 3; ++k)
    if (!world_points[k].allFinite() || !pixels[k].allFinite()) return 0;
  // Collinear or coincident world points: twice the triangle area over the longest side (distance to a line).
  const Eigen::Vector3d a = world_points[1] - world_points[0], b = world_points[2] - world_points[0];
  const double longest = std::max({a.norm(), b.norm(), (world_points[2] - world_points[1]).norm()});
  if (!(longest > 1e-9) || a.cross(b).norm() / longest < 1e-6) return 0;
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j)
      if ((pixels[i] - pixels[j]).norm() < 1e-3) return 0;

  std::vector<cv::Point3d> object(3);
  std::vector<cv::Point2d> image(3);
  for (int k = 0; k < 3; ++k) {
    object[k] = {world_points[k].x(), world_points[k].y(), world_points[k].z()};
    image[k] = {pixels[k].x(), pixels[k].y()};
  }
  const cv::Matx33d k_matrix(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  std::vector<cv::Mat> rvecs, tvecs;
  int n = 0;
  try {
    n = cv::solveP3P(object, image, k_matrix, cv::noArray(), rvecs, tvecs, cv::SOLVEPNP_P3P);
  } catch (const cv::Exception&) {
    return 0;
  }
  for (int s = 0; s < n; ++s) {
    cv::Mat r;
    cv::Rodrigues(rvecs[s], r);
    Eigen::Matrix3d rotation;
    Eigen::Vector3d t;
    cv::cv2eigen(r, rotation);
    cv::cv2eigen(tvecs[s], t);
    if (!rotation.allFinite() || !t.allFinite()) continue;
    Pose p = Pose::Identity();
    p.linear() = rotation;
    p.translation() = t;
    bool in_front = true;
    for (int k = 0; k < 3; ++k) in_front &= (p * world_points[k]).z() > 0.0;
    if (in_front) camera_from_world->push_back(p);
  }
  return static_cast<int>(camera_from_world->size());
}

}  // namespace btrf
