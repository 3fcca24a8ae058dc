#include "btrf/pipeline/model_loader.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <Eigen/Geometry>

#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "btrf/pipeline/model.h"
#include "btrf/pipeline/model_set.h"
#include "btrf/pipeline/rgb_relocalizer.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/rgb/rgb_model_file.h"

namespace btrf {

const char* toString(ModelKind kind) {
  return kind == ModelKind::kRgbd ? "RGB-D" : "RGB";
}

std::string siftForestPathFor(const std::string& model_path) {
  const std::filesystem::path p(model_path);
  if (p.extension() == ".btrf") return (p.parent_path() / (p.stem().string() + ".sift.btrf")).string();
  return model_path + ".sift.btrf";
}

std::shared_ptr<const Relocalizer> openRelocalizer(const std::string& path, const PipelineOptions& options,
                                                   const std::string& sift_path) {
  options.validate();
  if (isRgbModelFile(path)) {
    if (!sift_path.empty())
      throw Error(path + " is an RGB model: a SIFT forest (" + sift_path + ") joins an RGB-D model only");
    return std::make_shared<const RgbRelocalizer>(std::make_shared<const RgbForest>(loadRgbForest(path)), options.rgb);
  }
  return openRelocalizer(loadModel(path, sift_path), options);
}

std::vector<std::string> splitModelList(const std::string& list) {
  std::vector<std::string> out;
  std::stringstream in(list);
  std::string part;
  while (std::getline(in, part, ',')) {
    const size_t a = part.find_first_not_of(" \t"), b = part.find_last_not_of(" \t");
    if (a != std::string::npos) out.push_back(part.substr(a, b - a + 1));
  }
  return out;
}

std::string placementPathFor(const std::string& model_path) {
  const std::filesystem::path p(model_path);
  if (p.extension() == ".btrf") return (p.parent_path() / (p.stem().string() + ".placement.yaml")).string();
  return model_path + ".placement.yaml";
}

Pose parsePlacement(const std::string& text, const std::string& what) {
  std::string rest = text;
  for (char& c : rest)
    if (c == '[' || c == ']' || c == ',') c = ' ';
  std::istringstream values(rest);
  double v[7];
  for (double& x : v)
    if (!(values >> x) || !std::isfinite(x)) throw Error(what + ": map_from_model needs 7 numbers [x, y, z, qx, qy, qz, qw]");
  double extra;
  if (values >> extra) throw Error(what + ": map_from_model needs 7 numbers, not more");
  const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
  if (std::abs(q.norm() - 1.0) > 1e-3) throw Error(what + ": the quaternion of map_from_model is not of unit norm");
  Pose m = Pose::Identity();
  m.linear() = q.normalized().toRotationMatrix();
  m.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return m;
}

Pose readPlacement(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot open " + path + " (a model's placement)");
  std::string line;
  while (std::getline(in, line)) {
    line = line.substr(0, line.find('#'));
    const size_t key = line.find("map_from_model:");
    if (key != std::string::npos) return parsePlacement(line.substr(key + 15), path);
  }
  throw Error(path + ": no map_from_model line (map_from_model: [x, y, z, qx, qy, qz, qw])");
}

Pose placementOf(const std::string& model_path) {
  const std::string placement = placementPathFor(model_path);
  std::error_code ec;
  return std::filesystem::exists(placement, ec) ? readPlacement(placement) : Pose::Identity();
}

void writePlacement(const std::string& path, const Pose& m) {
  const Eigen::Quaterniond q(m.linear());
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out.precision(9);
    out << "# where this model's world frame lies in the map frame of a set of models (btrf docs/tools.md)\n"
        << "map_from_model: [" << m.translation().x() << ", " << m.translation().y() << ", " << m.translation().z()
        << ", " << q.x() << ", " << q.y() << ", " << q.z() << ", " << q.w() << "]\n";
    if (!out) throw Error("cannot write " + tmp);
  }
  std::filesystem::rename(tmp, path);
}

std::shared_ptr<const Relocalizer> openModels(const std::vector<std::string>& paths, const PipelineOptions& options) {
  if (paths.empty()) throw Error("no model file given");
  if (paths.size() == 1) return openRelocalizer(paths.front(), options);
  std::vector<ModelEntry> entries;
  for (const std::string& path : paths) {
    std::string name = std::filesystem::path(path).stem().string();
    for (const ModelEntry& e : entries)
      if (e.name == name) name += "_" + std::to_string(entries.size());
    entries.push_back({name, openRelocalizer(path, options), placementOf(path)});
  }
  return std::make_shared<const ModelSet>(std::move(entries));
}

}  // namespace btrf
