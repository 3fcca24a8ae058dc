// Readers of the frame-%06d.* layouts: 7-Scenes (seq-XX folders) and flat folders.
#include <cmath>
#include <map>
#include <regex>

#include "readers.h"

namespace btrf {
namespace dataset_detail {
namespace {

const std::regex kFrameColorFile(R"(frame-(\d{1,9})\.color\.(png|jpg|jpeg))");
const std::regex kSequenceFolder(R"(seq-(\d{1,6}))");

struct FrameFiles {
  std::string stem;  // "frame-000012"
  fs::path color;
  bool color_is_png = false;
};

// Colour files of a folder by frame index; a PNG wins over a JPEG of the same frame.
std::map<long, FrameFiles> findColorFiles(const fs::path& folder) {
  std::map<long, FrameFiles> frames;
  for (const fs::directory_entry& entry : listFolder(folder)) {
    const std::string file_name = entry.path().filename().string();
    std::smatch match;
    if (!std::regex_match(file_name, match, kFrameColorFile) || !isRegularFile(entry.path())) continue;
    const long index = std::stol(match[1].str());
    const bool is_png = match[2].str() == "png";
    auto found = frames.find(index);
    if (found != frames.end() && (found->second.color_is_png || !is_png)) continue;
    frames[index] = FrameFiles{"frame-" + match[1].str(), entry.path(), is_png};
  }
  return frames;
}

}  // namespace

Eigen::Matrix3d readIntrinsicsFile(const std::string& path) {
  const Eigen::Matrix3d k = readMatrix3(path);
  if (!(k.row(2) - Eigen::RowVector3d(0, 0, 1)).isZero(1e-9)) {
    throw Error(path + ": not a pinhole camera matrix (its last row must be 0 0 1)");
  }
  if (!std::isfinite(k(0, 0)) || !std::isfinite(k(1, 1)) || k(0, 0) <= 0.0 || k(1, 1) <= 0.0 ||
      !std::isfinite(k(0, 2)) || !std::isfinite(k(1, 2))) {
    throw Error(path + ": focal lengths must be positive and finite, the principal point finite");
  }
  return k;
}

bool isFrameColorFile(const std::string& file_name) {
  return std::regex_match(file_name, kFrameColorFile);
}

std::vector<FrameRecord> scanFrameFolder(const fs::path& folder, const std::string& name_prefix, double depth_scale_m) {
  std::vector<FrameRecord> records;
  for (const auto& [index, files] : findColorFiles(folder)) {
    FrameRecord record;
    record.name = name_prefix + files.stem;
    record.color_path = files.color.string();
    const fs::path depth = folder / (files.stem + ".depth.png");
    if (isRegularFile(depth)) record.depth_path = depth.string();
    record.depth_scale_m = depth_scale_m;
    const fs::path pose = folder / (files.stem + ".pose.txt");
    if (isRegularFile(pose)) {
      record.world_from_camera = readMatrix4(pose.string());
      record.has_pose = record.world_from_camera.allFinite();  // 12-Scenes writes -inf for lost tracking
      if (!record.has_pose) record.world_from_camera.setIdentity();
    }
    records.push_back(record);
  }
  return records;
}

Dataset readSevenScenes(const std::string& root) {
  std::map<long, fs::path> sequences;
  for (const fs::directory_entry& entry : listFolder(root)) {
    const std::string name = entry.path().filename().string();
    std::smatch match;
    if (std::regex_match(name, match, kSequenceFolder) && isDirectory(entry.path())) {
      sequences[std::stol(match[1].str())] = entry.path();
    }
  }
  Dataset dataset;
  for (const auto& [number, folder] : sequences) {
    const std::string prefix = folder.filename().string() + "/";
    for (FrameRecord& record : scanFrameFolder(folder, prefix, kMillimetre)) {
      dataset.frames.push_back(std::move(record));
    }
  }
  if (dataset.frames.empty()) {
    throw Error("no 7-Scenes frames in " + root + ": looked for seq-*/frame-*.color.png|jpg");
  }
  dataset.camera = CameraModel{585.0, 585.0, 320.0, 240.0, 640, 480};
  setCameraSizeFromFirstFrame(dataset);
  return dataset;
}

Dataset readFlat(const std::string& root) {
  Dataset dataset;
  dataset.frames = scanFrameFolder(root, "", kMillimetre);
  if (dataset.frames.empty()) throw Error("no frames in " + root + ": looked for frame-*.color.png|jpg");
  dataset.camera = CameraModel{585.0, 585.0, 320.0, 240.0, 640, 480};
  for (const char* file_name : {"camera-intrinsics.txt", "depth-intrinsics.txt"}) {
    const fs::path path = fs::path(root) / file_name;
    if (!isRegularFile(path)) continue;
    const Eigen::Matrix3d k = readIntrinsicsFile(path.string());
    dataset.camera.fx = k(0, 0);
    dataset.camera.fy = k(1, 1);
    dataset.camera.cx = k(0, 2);
    dataset.camera.cy = k(1, 2);
    break;
  }
  setCameraSizeFromFirstFrame(dataset);
  return dataset;
}

}  // namespace dataset_detail
}  // namespace btrf
