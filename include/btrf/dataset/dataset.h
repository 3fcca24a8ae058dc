#pragma once
// Dataset readers: the only file I/O of the core besides the model file.
//
// Formats (detected unless DatasetOptions::format says otherwise):
//  - SevenScenes: DIR/seq-XX/frame-%06d.{color.png|color.jpg,depth.png,pose.txt}, DIR/TrainSplit.txt and
//    DIR/TestSplit.txt (lines "sequenceN"). Intrinsics: fx = fy = 585, cx = 320, cy = 240 unless overridden.
//  - Flat: DIR/frame-%06d.{color.png|color.jpg,depth.png,pose.txt}, optional DIR/camera-intrinsics.txt or
//    DIR/depth-intrinsics.txt (3x3 K, text).
//  - TwelveScenes: DIR/info.txt (m_calibrationDepthIntrinsic, m_depthShift, sizes) and DIR/data/frame-%06d.*
//    (or the frames beside info.txt); frames whose pose holds non-finite values have no pose.
//  - Tum: DIR/rgb.txt, DIR/depth.txt, DIR/groundtruth.txt (timestamp tx ty tz qx qy qz qw), associated by
//    nearest timestamp (max 0.02 s); depth 16-bit at 5000 per metre; intrinsics 525/525/319.5/239.5.
//  - Cambridge: DIR/dataset_train.txt and DIR/dataset_test.txt (Cambridge Landmarks, colour only, see
//    cambridge.h); the split file is one of them (default: both), the intrinsics must be given (fx; fy = fx,
//    cx, cy the image centre unless given).
//
// Split file (any format): one entry per line, blank lines and '#' comments ignored. An entry is a
// sequence ("sequence3" or "seq-03": every frame of it) or a frame ("frame-000012", "12", "000012",
// "seq-01/frame-000012", or for TUM an rgb timestamp). Without a split file, every frame is used.
// Malformed files throw btrf::Error naming the file and the line.
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "btrf/geometry/camera.h"
#include "btrf/geometry/depth.h"
#include "btrf/geometry/depth_registration.h"
#include "btrf/geometry/frame.h"

namespace btrf {

enum class DatasetFormat { Auto, SevenScenes, Flat, TwelveScenes, Tum, Cambridge };

// "auto", "7scenes", "flat", "12scenes", "tum", "cambridge"; throws btrf::Error on anything else.
DatasetFormat parseDatasetFormat(const std::string& name);
std::string toString(DatasetFormat format);

struct IntrinsicsOverride {
  std::optional<double> fx, fy, cx, cy;
};

struct DatasetOptions {
  DatasetFormat format = DatasetFormat::Auto;
  std::string split_file;         // empty: every frame
  IntrinsicsOverride intrinsics;  // flags override what the dataset says
  // Depth not registered to colour (7-Scenes): the colour-from-depth translation, metres. The dataset's own
  // intrinsics are then the depth camera's, the intrinsics after the override the colour camera's; every depth
  // image is registered to the colour camera (btrf::registerDepth) and every pose moved to it.
  std::optional<Eigen::Vector3d> register_depth;
};

struct FrameRecord {
  std::string name;  // unique within the dataset, e.g. "seq-01/frame-000012"
  std::string color_path;
  std::string depth_path;              // empty when the frame has no depth
  double depth_scale_m = kMillimetre;  // metres per unit of a 16-bit depth PNG
  bool has_pose = false;
  Eigen::Matrix4d world_from_camera = Eigen::Matrix4d::Identity();
  double timestamp = 0.0;  // TUM only
};

struct Dataset {
  std::string root;
  DatasetFormat format = DatasetFormat::Flat;
  CameraModel camera;  // the camera of the frames load() returns (the colour camera when registering)
  std::optional<DepthRegistration> registration;  // set by DatasetOptions::register_depth
  std::vector<FrameRecord> frames;                // poses already moved to the colour camera when registering

  // Reads the images of frame i; depth through btrf::depthToMetres. Throws btrf::Error naming the file
  // when an image cannot be read or its size disagrees with the camera model.
  RgbdFrame load(size_t i) const;
};

// Loads every frame that has a ground-truth pose, in parallel (OpenMP), in dataset order. Throws the error of
// the first frame (in dataset order) that cannot be read.
std::vector<RgbdFrame> loadFramesWithPose(const Dataset& dataset);

// Opens DIR. Throws btrf::Error on a missing folder, an undetectable format or malformed files.
Dataset openDataset(const std::string& dir, const DatasetOptions& options = {});

// Detects the format of DIR; DatasetFormat::Auto when nothing matches.
DatasetFormat detectDatasetFormat(const std::string& dir);

// Reads a 4x4 row-major text matrix (7-Scenes pose.txt). Throws btrf::Error naming file and line.
Eigen::Matrix4d readMatrix4(const std::string& path);
// Reads a 3x3 row-major text matrix (intrinsics). Throws btrf::Error naming file and line.
Eigen::Matrix3d readMatrix3(const std::string& path);

}  // namespace btrf
