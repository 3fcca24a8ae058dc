// Reader of the TUM RGB-D layout: rgb.txt, depth.txt, groundtruth.txt, associated by nearest timestamp.
#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "btrf/dataset/trajectory.h"
#include "readers.h"

namespace btrf {
namespace dataset_detail {
namespace {

constexpr double kMaxTimeDifference = 0.02;  // seconds, as TUM's associate.py
constexpr double kTumDepthScale = 1.0 / 5000.0;

struct ListEntry {
  double timestamp = 0.0;
  std::string timestamp_text;
  std::string path;
  int line = 0;
};


double parseTimestamp(const std::string& token, const std::string& path, int line) {
  const double t = parseNumber(token, path, line);
  if (!std::isfinite(t)) throw lineError(path, line, "timestamp must be finite: '" + token + "'");
  return t;
}

// rgb.txt / depth.txt: "timestamp relative/path", '#' comments; sorted by timestamp.
std::vector<ListEntry> readImageList(const std::string& path) {
  const std::vector<std::string> lines = readLines(path);
  std::vector<ListEntry> entries;
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = static_cast<int>(i) + 1;
    const std::vector<std::string> tokens = splitTokens(stripComment(lines[i]));
    if (tokens.empty()) continue;
    if (tokens.size() != 2) {
      throw lineError(path, line, "expected 2 fields (timestamp filename), found " + std::to_string(tokens.size()));
    }
    entries.push_back(ListEntry{parseTimestamp(tokens[0], path, line), tokens[0], tokens[1], line});
  }
  std::stable_sort(entries.begin(), entries.end(),
                   [](const ListEntry& a, const ListEntry& b) { return a.timestamp < b.timestamp; });
  return entries;
}

// Index of the element of a timestamp-sorted vector nearest to t within kMaxTimeDifference; -1 if none.
template <typename T>
long nearest(const std::vector<T>& sorted, double t) {
  const auto after =
      std::lower_bound(sorted.begin(), sorted.end(), t, [](const T& e, double value) { return e.timestamp < value; });
  long best = -1;
  double best_dt = kMaxTimeDifference;
  for (auto it : {after - (after == sorted.begin() ? 0 : 1), after}) {
    if (it == sorted.end()) continue;
    const double dt = std::abs(it->timestamp - t);
    if (dt <= best_dt) {
      best_dt = dt;
      best = it - sorted.begin();
    }
  }
  return best;
}

std::string existingFile(const std::string& root, const ListEntry& entry, const std::string& list_path) {
  const std::string path = (fs::path(root) / entry.path).string();
  if (!isRegularFile(path)) throw lineError(list_path, entry.line, "missing image " + path);
  return path;
}

}  // namespace

Dataset readTum(const std::string& root) {
  const std::string rgb_list = (fs::path(root) / "rgb.txt").string();
  const std::string depth_list = (fs::path(root) / "depth.txt").string();
  const std::string gt_path = (fs::path(root) / "groundtruth.txt").string();
  const std::vector<ListEntry> rgb = readImageList(rgb_list);
  const std::vector<ListEntry> depth = readImageList(depth_list);
  // groundtruth.txt is optional (TUM's validation sequences have none): then no frame has a pose.
  const Trajectory trajectory = isRegularFile(gt_path) ? readTumTrajectory(gt_path) : Trajectory{};
  const std::vector<TimedPose>& poses = trajectory.poses();
  Dataset dataset;
  dataset.camera = CameraModel{525.0, 525.0, 319.5, 239.5, 640, 480};
  for (const ListEntry& entry : rgb) {
    const long d = nearest(depth, entry.timestamp);
    if (d < 0) continue;  // no depth image within 0.02 s: the frame is dropped
    FrameRecord record;
    record.name = "rgb/" + entry.timestamp_text;
    record.timestamp = entry.timestamp;
    record.color_path = existingFile(root, entry, rgb_list);
    record.depth_path = existingFile(root, depth[d], depth_list);
    record.depth_scale_m = kTumDepthScale;
    const long p = nearest(poses, entry.timestamp);
    record.has_pose = p >= 0;
    if (record.has_pose) record.world_from_camera = poses[p].world_from_camera;
    dataset.frames.push_back(std::move(record));
  }
  if (dataset.frames.empty()) {
    throw Error("no TUM frames in " + root + ": no entry of rgb.txt has a depth image within 0.02 s");
  }
  setCameraSizeFromFirstFrame(dataset);
  return dataset;
}

}  // namespace dataset_detail
}  // namespace btrf
