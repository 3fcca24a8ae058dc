#include "btrf/pipeline/model.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "btrf/map/map_refinement.h"
#include "btrf/pipeline/model_loader.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/rgb/keypoint_matching.h"
#include "btrf/rgb/rgb_model_file.h"

namespace btrf {

std::string Model::describe() const {
  std::ostringstream s;
  if (!forest) return "no forest";
  const PoseCalibration& k = forest->poseCalibration();
  s << forest->numTrees() << " trees, pose calibration ";
  if (k.fitted_poses > 0)
    s << "fitted on " << k.fitted_poses << " held-out poses";
  else
    s << "the default fit";
  s << ", ";
  if (forest->keypointMap())
    s << forest->keypointMap()->size() << " keypoints";
  else
    s << "no keypoint map";
  s << ", " << (sift ? "a SIFT forest" : "no SIFT forest") << ", ";
  if (map)
    s << "a map of " << map->size() << " points" << (refiner ? "" : " (too small to refine against)");
  else
    s << "no map";
  return s.str();
}

Model loadModel(const std::string& path, const std::string& given_sift_path) {
  if (!std::ifstream(path, std::ios::binary)) throw Error("cannot open " + path + " (a model file)");
  if (isRgbModelFile(path))
    throw Error(path + " is an RGB-only model (btrf_train --mode rgb): it has no RGB-D forest, map or keypoint map");
  std::string sift_path = given_sift_path;
  const bool beside = sift_path.empty();
  if (beside) {
    std::error_code ec;
    const std::string companion = siftForestPathFor(path);
    if (std::filesystem::exists(companion, ec)) sift_path = companion;
  }
  Model model;
  if (!sift_path.empty()) {
    if (!std::ifstream(sift_path, std::ios::binary))
      throw Error("cannot open " + sift_path + " (the SIFT forest's model)");
    if (!isRgbModelFile(sift_path))
      throw Error(sift_path + " is not an RGB model (btrf_train --mode rgb): it has no SIFT forest to join " + path);
    try {
      model.sift = std::make_shared<const RgbForest>(loadRgbForest(sift_path));
    } catch (const Error& e) {
      if (!beside) throw;
      throw Error(std::string(e.what()) + " (the SIFT forest beside the model " + path +
                  ": remove it to run without it, or train again)");
    }
  }
  model.forest = std::make_shared<const Forest>(loadForest(path));
  MapBeside map = openMapBeside(path);
  model.map = std::move(map.cloud);
  model.normals = std::move(map.normals);
  model.refiner = std::move(map.refiner);
  return model;
}

void saveModel(const Model& model, const std::string& path, bool force) {
  if (!model.forest) throw Error("saveModel: the model has no forest");
  std::vector<std::string> files{path};
  if (model.sift) files.push_back(siftForestPathFor(path));
  if (model.map) files.push_back(mapPathFor(path));
  if (!force)
    for (const std::string& f : files) {
      std::error_code ec;
      if (std::filesystem::exists(f, ec)) throw Error(f + " exists; pass force (--force) to replace it");
    }
  // The companions first, the forest last: a model file that is there has its companions beside it.
  if (model.map) {
    if (model.normals && model.normals->size() == model.map->size())
      saveMapCloud(mapPathFor(path), *model.map, *model.normals);
    else
      saveMapCloud(mapPathFor(path), *model.map);
  }
  if (model.sift) saveRgbForest(*model.sift, siftForestPathFor(path));
  saveForest(*model.forest, path);
}

std::shared_ptr<const Relocalizer> openRelocalizer(const Model& model, const PipelineOptions& options) {
  if (!model.forest) throw Error("openRelocalizer: the model has no forest");
  options.validate();
  // The matcher only over the forest's own keypoint map.
  std::shared_ptr<const KeypointMatcher> matcher =
      model.matcher && model.forest->keypointMap() && &model.matcher->map() == model.forest->keypointMap().get()
          ? model.matcher
          : nullptr;
  return std::make_shared<const RgbdRelocalizer>(model.forest, options.rgbd, model.sift, std::move(matcher),
                                                 model.refiner);
}

}  // namespace btrf
