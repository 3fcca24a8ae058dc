#pragma once
// An RGB-D frame as the core uses it.
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "btrf/geometry/camera.h"

namespace btrf {

struct RgbdFrame {
  std::string name;    // e.g. "seq-01/frame-000012"; for messages only
  cv::Mat color;       // CV_8UC3, BGR
  cv::Mat depth;       // CV_32FC1 metres, NaN where invalid (btrf::depthToMetres); empty: RGB only
  CameraModel camera;  // intrinsics used for both images (depth treated as registered to colour)
  bool has_pose = false;
  Eigen::Matrix4d world_from_camera = Eigen::Matrix4d::Identity();  // ground truth, as the dataset gives it

  // Throws btrf::Error when the colour image is not 8-bit BGR, the depth is not CV_32FC1, or sizes differ
  // from each other or from the camera model.
  void validate() const;
};

}  // namespace btrf
