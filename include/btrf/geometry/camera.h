#pragma once
// Pinhole camera model (no distortion): u = fx * x / z + cx, v = fy * y / z + cy.
#include <Eigen/Core>

namespace btrf {

// Pixel coordinates are stored in 16 bits (btrf::PixelSample): larger images are rejected.
constexpr int kMaxImageSide = 65535;

struct CameraModel {
  double fx = 585.0;
  double fy = 585.0;
  double cx = 320.0;
  double cy = 240.0;
  int width = 640;
  int height = 480;

  // Throws btrf::Error when a focal length is not positive and finite or the size is not in [1, 65535].
  void validate() const;

  // Camera-frame point of pixel (u, v) at depth z (metres along the optical axis).
  Eigen::Vector3d unproject(double u, double v, double z) const { return {(u - cx) * z / fx, (v - cy) * z / fy, z}; }
  Eigen::Vector2d project(const Eigen::Vector3d& p_camera) const {
    return {fx * p_camera.x() / p_camera.z() + cx, fy * p_camera.y() / p_camera.z() + cy};
  }
  bool operator==(const CameraModel& o) const {
    return fx == o.fx && fy == o.fy && cx == o.cx && cy == o.cy && width == o.width && height == o.height;
  }
};

}  // namespace btrf
