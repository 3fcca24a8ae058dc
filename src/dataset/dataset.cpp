// Dataset formats, detection, openDataset and Dataset::load.
#include "btrf/dataset/dataset.h"

#include <regex>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "btrf/dataset/cambridge.h"
#include "readers.h"

namespace btrf {

using namespace dataset_detail;

namespace {

// cv::imread that reports failures as btrf::Error naming the file.
cv::Mat readImage(const std::string& path, int flags, const std::string& what) {
  if (!isRegularFile(path)) throw Error("missing " + what + " image: " + path);
  cv::Mat image;
  try {
    image = cv::imread(path, flags);
  } catch (const cv::Exception& e) {
    throw Error("cannot read " + what + " image " + path + ": " + e.what());
  }
  if (image.empty()) throw Error("cannot read " + what + " image: " + path);
  return image;
}

// IMREAD_UNCHANGED, not IMREAD_ANYDEPTH: a 16-bit 3-channel PNG is refused instead of turned grey.
cv::Mat readRawDepth(const std::string& path) {
  const cv::Mat raw = readImage(path, cv::IMREAD_UNCHANGED, "depth");
  if (raw.type() != CV_16UC1) {
    throw Error("depth image " + path + " must be 16-bit unsigned, one channel (found " +
                std::to_string(raw.channels()) + " channel(s) of OpenCV depth " + std::to_string(raw.depth()) + ")");
  }
  return raw;
}

bool hasSequenceFolder(const std::vector<fs::directory_entry>& entries) {
  static const std::regex kSequenceFolder(R"(seq-\d{1,6})");
  for (const fs::directory_entry& entry : entries) {
    if (std::regex_match(entry.path().filename().string(), kSequenceFolder) && isDirectory(entry.path())) {
      return true;
    }
  }
  return false;
}

bool hasFrameColorFile(const std::vector<fs::directory_entry>& entries) {
  for (const fs::directory_entry& entry : entries) {
    if (isFrameColorFile(entry.path().filename().string()) && isRegularFile(entry.path())) return true;
  }
  return false;
}

Dataset readFormat(DatasetFormat format, const std::string& dir) {
  switch (format) {
    case DatasetFormat::SevenScenes:
      return readSevenScenes(dir);
    case DatasetFormat::Flat:
      return readFlat(dir);
    case DatasetFormat::TwelveScenes:
      return readTwelveScenes(dir);
    case DatasetFormat::Tum:
      return readTum(dir);
    case DatasetFormat::Cambridge:  // opened by openCambridgeFolder (it needs the options)
    case DatasetFormat::Auto:
      break;
  }
  throw Error("cannot detect the dataset format of " + dir +
              ": looked for info.txt (12-Scenes), rgb.txt and depth.txt (TUM), dataset_train.txt and dataset_test.txt "
              "(Cambridge Landmarks), seq-* folders (7-Scenes) and frame-*.color.png|jpg files (flat folder)");
}

void applyIntrinsicsOverride(const IntrinsicsOverride& o, CameraModel& camera) {
  if (o.fx) camera.fx = *o.fx;
  if (o.fy) camera.fy = *o.fy;
  if (o.cx) camera.cx = *o.cx;
  if (o.cy) camera.cy = *o.cy;
}

}  // namespace

namespace dataset_detail {

void setCameraSizeFromFirstFrame(Dataset& dataset) {
  if (dataset.frames.empty()) return;
  const FrameRecord& first = dataset.frames.front();
  const cv::Mat image = first.depth_path.empty() ? readImage(first.color_path, cv::IMREAD_COLOR, "colour")
                                                 : readRawDepth(first.depth_path);
  dataset.camera.width = image.cols;
  dataset.camera.height = image.rows;
}

}  // namespace dataset_detail

DatasetFormat parseDatasetFormat(const std::string& name) {
  if (name == "auto") return DatasetFormat::Auto;
  if (name == "7scenes") return DatasetFormat::SevenScenes;
  if (name == "flat") return DatasetFormat::Flat;
  if (name == "12scenes") return DatasetFormat::TwelveScenes;
  if (name == "tum") return DatasetFormat::Tum;
  if (name == "cambridge") return DatasetFormat::Cambridge;
  throw Error("unknown dataset format '" + name + "' (expected auto, 7scenes, flat, 12scenes, tum or cambridge)");
}

std::string toString(DatasetFormat format) {
  switch (format) {
    case DatasetFormat::Auto:
      return "auto";
    case DatasetFormat::SevenScenes:
      return "7scenes";
    case DatasetFormat::Flat:
      return "flat";
    case DatasetFormat::TwelveScenes:
      return "12scenes";
    case DatasetFormat::Tum:
      return "tum";
    case DatasetFormat::Cambridge:
      return "cambridge";
  }
  return "unknown";
}

DatasetFormat detectDatasetFormat(const std::string& dir) {
  const fs::path root(dir);
  if (!isDirectory(root)) return DatasetFormat::Auto;
  if (isRegularFile(root / "info.txt")) return DatasetFormat::TwelveScenes;
  if (isRegularFile(root / "rgb.txt") && isRegularFile(root / "depth.txt")) return DatasetFormat::Tum;
  if (isRegularFile(root / "dataset_train.txt") && isRegularFile(root / "dataset_test.txt"))
    return DatasetFormat::Cambridge;
  std::vector<fs::directory_entry> entries;
  try {
    entries = listFolder(root);
  } catch (const Error&) {
    return DatasetFormat::Auto;
  }
  if (hasSequenceFolder(entries)) return DatasetFormat::SevenScenes;
  if (hasFrameColorFile(entries)) return DatasetFormat::Flat;
  return DatasetFormat::Auto;
}

Dataset openDataset(const std::string& dir, const DatasetOptions& options) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) throw Error("dataset folder does not exist: " + dir);
  if (!isDirectory(dir)) throw Error("dataset path is not a folder: " + dir);
  const DatasetFormat format = options.format == DatasetFormat::Auto ? detectDatasetFormat(dir) : options.format;
  if (format == DatasetFormat::Cambridge) {
    if (options.register_depth) throw Error("dataset " + dir + ": Cambridge Landmarks has no depth to register");
    return openCambridgeFolder(dir, options);
  }
  Dataset dataset = readFormat(format, dir);
  dataset.root = dir;
  dataset.format = format;
  CameraModel depth_camera = dataset.camera;
  // A flat folder may hold both intrinsics files; the reader takes camera-intrinsics.txt first, the depth
  // camera is depth-intrinsics.txt's.
  const fs::path depth_k = fs::path(dir) / "depth-intrinsics.txt";
  if (options.register_depth && format == DatasetFormat::Flat && isRegularFile(depth_k)) {
    const Eigen::Matrix3d k = readIntrinsicsFile(depth_k.string());
    depth_camera.fx = k(0, 0);
    depth_camera.fy = k(1, 1);
    depth_camera.cx = k(0, 2);
    depth_camera.cy = k(1, 2);
  }
  applyIntrinsicsOverride(options.intrinsics, dataset.camera);
  try {
    dataset.camera.validate();
    if (options.register_depth) {
      dataset.registration = DepthRegistration{depth_camera, dataset.camera, *options.register_depth};
      dataset.registration->validate();
    }
  } catch (const Error& e) {
    throw Error("dataset " + dir + ": " + e.what());
  }
  if (!options.split_file.empty()) applySplit(dataset, options.split_file);
  if (dataset.registration)
    for (FrameRecord& f : dataset.frames)
      if (f.has_pose) f.world_from_camera = colourPoseFromDepthPose(f.world_from_camera, *dataset.registration);
  return dataset;
}

RgbdFrame Dataset::load(size_t i) const {
  if (i >= frames.size()) {
    throw Error("frame index " + std::to_string(i) + " out of range: dataset " + root + " has " +
                std::to_string(frames.size()) + " frames");
  }
  const FrameRecord& record = frames[i];
  RgbdFrame frame;
  frame.name = record.name;
  frame.camera = camera;
  frame.has_pose = record.has_pose;
  frame.world_from_camera = record.world_from_camera;
  if (!record.depth_path.empty()) {
    const cv::Mat raw = readRawDepth(record.depth_path);
    const CameraModel& depth_camera = registration ? registration->depth_camera : camera;
    if (raw.cols != depth_camera.width || raw.rows != depth_camera.height) {
      throw Error("depth image " + record.depth_path + " is " + std::to_string(raw.cols) + "x" +
                  std::to_string(raw.rows) + " but the camera of dataset " + root + " is " +
                  std::to_string(depth_camera.width) + "x" + std::to_string(depth_camera.height));
    }
    frame.depth = depthToMetres(raw, record.depth_scale_m);
    if (registration) frame.depth = registerDepth(frame.depth, *registration);
  }
  // The depth image is the reference (the package treats depth as registered to colour): a colour image of
  // another size (12-Scenes: 1296x968 colour, 640x480 depth) is resized to the camera size, INTER_AREA.
  frame.color = readImage(record.color_path, cv::IMREAD_COLOR, "colour");
  const cv::Size size(camera.width, camera.height);
  if (frame.color.size() != size) cv::resize(frame.color, frame.color, size, 0.0, 0.0, cv::INTER_AREA);
  frame.validate();
  return frame;
}

}  // namespace btrf
