#pragma once
// An RGB-D model in memory: everything a relocalizer of one scene is made of, whether it was read from files or
// learnt live (learning/model_builder.h builds it, learning/live_learner.h keeps one up to date). The files of a
// model at PATH (all but the first optional):
//   PATH                    the forest (forest/model_file.h): trees, pose calibration, keypoint map, depth registration
//   siftForestPathFor(PATH) the SIFT forest trained beside it (btrf_train --sift-forest 1)
//   mapPathFor(PATH)        the scene's map cloud with its normals (what the verifier and the refinement score against)
// loadModel and saveModel are the only codec of that set; openRelocalizer(Model) the only maker of its relocalizer.
#include <memory>
#include <string>

#include "btrf/forest/forest.h"
#include "btrf/map/map_cloud.h"
#include "btrf/pipeline/options.h"
#include "btrf/pipeline/relocalizer.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

class MapRefiner;
class KeypointMatcher;

struct Model {
  std::shared_ptr<const Forest> forest;   // never null in a valid model
  std::shared_ptr<const RgbForest> sift;  // null: no SIFT forest
  std::shared_ptr<const MapCloud> map;    // null: no map (no verifier, no refinement, an empty ~map_cloud)
  std::shared_ptr<const MapNormals> normals;   // the map's, one per point (null with no map)
  std::shared_ptr<const MapRefiner> refiner;   // over map and normals; null without a map or with too small a one
  // The kd-tree over the forest's keypoint map, when built already (null: openRelocalizer builds it): a model that
  // is installed again and again (live learning) builds it once per keypoint map.
  std::shared_ptr<const KeypointMatcher> matcher;

  // What the model holds, for logs and ~status ("5 trees, calibration fitted on 120 poses, 3 400 keypoints, ...").
  std::string describe() const;
};

// Reads the RGB-D model at path and the files beside it. sift_path: a SIFT forest from another file (empty: the one
// beside the model, when there is one). Throws btrf::Error naming the file at fault (an RGB-only model at path
// included: it is opened by openRelocalizer(path) only).
Model loadModel(const std::string& path, const std::string& sift_path = "");

// Writes the model's files (each atomically: a temporary file, then a rename). Without force an existing file of
// the set is never replaced: the call throws before anything is written. A map without normals gets them computed.
void saveModel(const Model& model, const std::string& path, bool force);

// The RGB-D relocalizer over the model's parts (shared, not copied). Throws btrf::Error for a model without a
// forest or invalid options.
std::shared_ptr<const Relocalizer> openRelocalizer(const Model& model, const PipelineOptions& options);

}  // namespace btrf
