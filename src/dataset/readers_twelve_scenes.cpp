// Reader of the 12-Scenes layout: DIR/info.txt and DIR/data/frame-%06d.* (or the frames beside info.txt).
#include <cmath>
#include <map>

#include "readers.h"

namespace btrf {
namespace dataset_detail {
namespace {

struct InfoValue {
  std::string text;
  int line = 0;
};

// info.txt: one "key = value" per line; blank lines and '#' lines are ignored.
std::map<std::string, InfoValue> readInfoFile(const std::string& path) {
  const std::vector<std::string> lines = readLines(path);
  std::map<std::string, InfoValue> values;
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = static_cast<int>(i) + 1;
    const std::string text = stripComment(lines[i]);
    if (text.empty()) continue;
    const size_t equals = text.find('=');
    const std::string key = equals == std::string::npos ? "" : stripComment(text.substr(0, equals));
    if (key.empty() || splitTokens(key).size() != 1) {
      throw lineError(path, line, "expected 'key = value', found '" + text + "'");
    }
    values[key] = InfoValue{stripComment(text.substr(equals + 1)), line};
  }
  return values;
}

const InfoValue& requireKey(const std::map<std::string, InfoValue>& info, const std::string& key,
                            const std::string& path) {
  const auto found = info.find(key);
  if (found == info.end()) throw Error(path + ": missing key " + key);
  return found->second;
}

std::vector<double> numbersOf(const InfoValue& value, const std::string& key, const std::string& path) {
  std::vector<double> numbers;
  for (const std::string& token : splitTokens(value.text)) {
    numbers.push_back(parseNumber(token, path, value.line));
  }
  for (double v : numbers) {
    if (!std::isfinite(v)) throw lineError(path, value.line, key + " holds a non-finite value");
  }
  return numbers;
}

double positiveNumber(const std::map<std::string, InfoValue>& info, const std::string& key, const std::string& path,
                      bool integral) {
  const InfoValue& value = requireKey(info, key, path);
  const std::vector<double> numbers = numbersOf(value, key, path);
  const bool integral_ok =
      !integral || (numbers.size() == 1 && numbers[0] == std::floor(numbers[0]) && numbers[0] <= 1e6);
  if (numbers.size() != 1 || !(numbers[0] > 0.0) || !integral_ok) {
    throw lineError(path, value.line, key + " must be one positive " + (integral ? "integer (at most 1e6)" : "number"));
  }
  return numbers[0];
}

// fx, fy, cx, cy from m_calibrationDepthIntrinsic: a row-major 4x4 (as 12-Scenes writes it) or 3x3 K.
void readDepthIntrinsic(const std::map<std::string, InfoValue>& info, const std::string& path, CameraModel& camera) {
  const std::string key = "m_calibrationDepthIntrinsic";
  const InfoValue& value = requireKey(info, key, path);
  const std::vector<double> k = numbersOf(value, key, path);
  if (k.size() != 16 && k.size() != 9) {
    throw lineError(path, value.line, key + " must hold 16 (4x4) or 9 (3x3) values, found " + std::to_string(k.size()));
  }
  const size_t stride = k.size() == 16 ? 4 : 3;
  camera.fx = k[0];
  camera.cx = k[2];
  camera.fy = k[stride + 1];
  camera.cy = k[stride + 2];
  if (!(camera.fx > 0.0) || !(camera.fy > 0.0)) {
    throw lineError(path, value.line, key + ": focal lengths must be positive");
  }
}

}  // namespace

Dataset readTwelveScenes(const std::string& root) {
  const std::string info_path = (fs::path(root) / "info.txt").string();
  const std::map<std::string, InfoValue> info = readInfoFile(info_path);
  Dataset dataset;
  readDepthIntrinsic(info, info_path, dataset.camera);
  dataset.camera.width = static_cast<int>(positiveNumber(info, "m_depthWidth", info_path, true));
  dataset.camera.height = static_cast<int>(positiveNumber(info, "m_depthHeight", info_path, true));
  const double depth_scale_m = 1.0 / positiveNumber(info, "m_depthShift", info_path, false);
  const fs::path data = fs::path(root) / "data";
  const fs::path folder = isDirectory(data) ? data : fs::path(root);
  dataset.frames = scanFrameFolder(folder, "", depth_scale_m);
  if (dataset.frames.empty()) {
    throw Error("no 12-Scenes frames in " + folder.string() + ": looked for frame-*.color.jpg|png");
  }
  return dataset;
}

}  // namespace dataset_detail
}  // namespace btrf
