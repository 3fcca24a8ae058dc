#pragma once
// Sparse SfM models as training data of the RGB-only forest: COLMAP's text export (cameras.txt, images.txt,
// points3D.txt) and, through the same SfmModel, VisualSfM's .nvm (btrf/dataset/cambridge.h).
//
// COLMAP conventions (colmap.github.io/format.html): images.txt holds two lines per image,
// "IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME" (camera_from_world, Hamilton quaternion) and
// "X Y POINT3D_ID ..." (pixel coordinates, the image's top-left pixel centre at 0.5, 0.5; POINT3D_ID -1 when
// not triangulated); points3D.txt "POINT3D_ID X Y Z R G B ERROR TRACK...". Camera models read: SIMPLE_PINHOLE
// (f cx cy), PINHOLE (fx fy cx cy), SIMPLE_RADIAL (f cx cy k), RADIAL (f cx cy k1 k2). Others are refused.
// Malformed lines throw btrf::Error naming the file and the line.
#include <cstdint>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "btrf/geometry/camera.h"
#include "btrf/geometry/pose.h"

namespace btrf {

// A pinhole camera with radial distortion: x_d = x (1 + k1 r^2 + k2 r^4) on normalised coordinates.
struct SfmCamera {
  CameraModel pinhole;
  double k1 = 0.0, k2 = 0.0;
  bool hasDistortion() const { return k1 != 0.0 || k2 != 0.0; }
  // Distorted pixel -> the pixel of the undistorted pinhole image (fixed-point iteration).
  Eigen::Vector2d undistort(const Eigen::Vector2d& pixel) const;
  Eigen::Vector2d distort(const Eigen::Vector2d& undistorted_pixel) const;
};

struct SfmImage {
  std::string name;  // path relative to the image folder
  int camera = 0;    // key into SfmModel::cameras
  Pose camera_from_world = Pose::Identity();
  std::vector<Eigen::Vector2d> keypoints;  // observed pixels (distorted, as in the image file)
  std::vector<int64_t> point_ids;          // 3D point of each keypoint, -1 if none
};

struct SfmModel {
  std::map<int, SfmCamera> cameras;
  std::vector<SfmImage> images;  // in file order
  std::unordered_map<int64_t, Eigen::Vector3d> points;
  const SfmCamera& camera(const SfmImage& image) const;  // throws btrf::Error on an unknown id
};

// Reads DIR/cameras.txt, DIR/images.txt, DIR/points3D.txt. Throws btrf::Error naming file and line.
SfmModel readColmapText(const std::string& dir);

// Writes a model as COLMAP text (cameras as PINHOLE or RADIAL, pixel coordinates as they are).
void writeColmapText(const SfmModel& model, const std::string& dir);

// The world points observed in an image, projected into the undistorted image: pixel and scene coordinate.
struct SfmObservation {
  Eigen::Vector2d pixel;
  Eigen::Vector3d world;
};
std::vector<SfmObservation> projectObservations(const SfmModel& model, const SfmImage& image);

}  // namespace btrf
