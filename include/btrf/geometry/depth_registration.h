#pragma once
// Registration of a depth image to the colour camera, for datasets whose depth is not registered (7-Scenes:
// raw Kinect depth, the two cameras a few centimetres apart, their intrinsics different). Each depth pixel is
// lifted with the depth camera's intrinsics, moved by the colour-from-depth translation (the rotation between
// the two cameras is taken as the identity) and projected into the colour camera; the nearest surface wins.
// The registered depth is then read at the colour pixel, as the rest of the package expects.
//
// Two measured parts (docs/results.md, "Depth registered to colour"): registerDepth, and
// estimateDepthRegistration, which finds the colour focal length and the translation from images alone by
// aligning the depth image's occluding edges with the colour image's gradients (no pose is used).
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "btrf/geometry/camera.h"

namespace btrf {

struct DepthRegistration {
  CameraModel depth_camera;   // the depth image's intrinsics and size
  CameraModel colour_camera;  // the registered depth's (the colour image's)
  // Position of a point in the colour camera's frame minus its position in the depth camera's, metres.
  Eigen::Vector3d colour_from_depth = Eigen::Vector3d::Zero();

  // Throws btrf::Error when a camera is invalid or the translation is not finite or longer than 0.5 m.
  void validate() const;
};

// depth_m: CV_32FC1 metres of the depth camera's size, NaN (or any invalid value) where invalid. Returns
// CV_32FC1 metres of the colour camera's size: each depth pixel is splatted onto the 2x2 colour pixels around
// its projection, the nearest depth kept; NaN where no depth lands (occlusion shadows, the borders). Throws
// btrf::Error on a wrong type or size.
cv::Mat registerDepth(const cv::Mat& depth_m, const DepthRegistration& registration);

// The colour camera's pose from the depth camera's (world_from_camera of each): the ground truth of a dataset
// whose poses are the depth camera's (7-Scenes: KinectFusion on the depth), moved to the colour camera.
Eigen::Matrix4d colourPoseFromDepthPose(const Eigen::Matrix4d& world_from_depth, const DepthRegistration& registration);

struct DepthRegistrationSearch {
  // Colour focal lengths searched (fy = fx, the colour principal point is the depth camera's); 0: 0.8 and 1.05
  // times the depth camera's fx.
  double min_fx = 0.0, max_fx = 0.0;
  double max_translation_m = 0.06;       // |x| and |y| of the translation searched (at most 0.2); z is 0
  double min_inverse_depth_step = 0.15;  // a depth edge: inverse depth changes by this (1/m) per pixel
};

struct DepthRegistrationEstimate {
  double fx = 0.0;                                              // colour focal length (= fy)
  Eigen::Vector3d colour_from_depth = Eigen::Vector3d::Zero();  // z is 0
  double score = 0.0;             // normalized correlation of depth edges with colour gradients, in [0, 1]
  double score_same_pixel = 0.0;  // the same with the depth read at the colour pixel (no registration)
  int frames = 0;
  long edge_pixels = 0;
};

// colour: 8-bit BGR (or grey) images, depth_m: CV_32FC1 metres of the same frames, seen by depth_camera; the
// colour images must have the depth camera's size. Throws btrf::Error on mismatched inputs, on search ranges
// beyond 4 x the depth camera's fx or 0.2 m, or when the frames have fewer than 1000 depth-edge pixels in all.
DepthRegistrationEstimate estimateDepthRegistration(const std::vector<cv::Mat>& colour,
                                                    const std::vector<cv::Mat>& depth_m,
                                                    const CameraModel& depth_camera,
                                                    const DepthRegistrationSearch& search = {});

}  // namespace btrf
