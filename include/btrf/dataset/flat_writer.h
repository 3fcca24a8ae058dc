#pragma once
// Writes the flat-folder layout that btrf::openDataset reads back (DatasetFormat::Flat):
//   DIR/frame-%06d.color.png   8-bit BGR as PNG (lossless)
//   DIR/frame-%06d.depth.png   16-bit millimetres, 0 invalid (when the frame has depth)
//   DIR/frame-%06d.pose.txt    4x4 world_from_camera, row-major text (when the frame has a pose)
//   DIR/camera-intrinsics.txt  3x3 K of the camera
// btrf_make_synthetic and btrf_bag_to_dataset write their folders with it.
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "btrf/geometry/camera.h"
#include "btrf/geometry/frame.h"

namespace btrf {

// "frame-%06d".
std::string flatFrameStem(int index);

// Creates DIR (and its parents) when missing; throws btrf::Error when it cannot.
void createFolder(const std::string& dir);

// Writes DIR/camera-intrinsics.txt. Throws btrf::Error naming the file on failure.
void writeFlatIntrinsics(const std::string& dir, const CameraModel& camera);

// Writes frame `index` (colour, depth when present, pose when frame.has_pose) into DIR. Throws btrf::Error naming
// the file that could not be written.
void writeFlatFrame(const std::string& dir, int index, const RgbdFrame& frame);

// Metric depth (CV_32FC1, NaN or <= 0 invalid) as 16-bit millimetres, 0 invalid, rounded (saturating at 65.534 m).
cv::Mat depthToMillimetres(const cv::Mat& depth_m);

// Rows of a matrix as text, "%.9e" values separated by spaces, one row per line.
std::string matrixText(const Eigen::MatrixXd& m);

// Writes `text` to `path` (truncating). Throws btrf::Error naming the file on failure.
void writeTextFile(const std::string& path, const std::string& text);

}  // namespace btrf
