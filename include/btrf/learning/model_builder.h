#pragma once
// The one recipe of an RGB-D model and the one builder that follows it: btrf_train (a dataset or a bag) turns its
// flags into a ModelRecipe and calls buildModel; live learning (learning/live_learner.h) calls the same stages on
// its keyframes in the background. The stages, in order:
//   forest       trainForest on the frames (recipe.training)
//   calibration  the pose calibration: cross-validation on the frames (recipe.calibration.folds > 0), or fitted on
//                held-out frames the caller relocalized
//                (pipeline/calibration.h calibrationFromHeldOut; live learning), else the documented default fit
//   keypoints    the keypoint map of the keyframes (recipe.keypoint_map)
//   sift         the SIFT forest beside the model (recipe.sift_forest)
//   map          the map cloud and its normals, and the refiner over them (recipe.map.voxel_m > 0)
// progress: a line per stage (and per tree while training); stop: asked between stages and tree levels, and
// true abandons the build (BuildStopped).
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "btrf/forest/trainer.h"
#include "btrf/geometry/depth_registration.h"
#include "btrf/map/map_cloud.h"
#include "btrf/pipeline/calibration.h"
#include "btrf/pipeline/model.h"
#include "btrf/pipeline/rgbd_options.h"
#include "btrf/rgb/keypoint_matching.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

struct ModelRecipe {
  TrainingOptions training;
  CalibrationOptions calibration;       // folds 0: no cross-validation
  RgbdRelocalizerOptions relocalizer;   // the calibration's relocalizations
  bool keypoint_map = true;
  KeypointMapOptions keypoints;
  bool sift_forest = false;
  RgbTrainingOptions sift;              // its seed and threads follow training's
  MapCloudOptions map;                  // voxel_m 0: no map
  std::optional<DepthRegistration> depth_registration;  // how the frames' depth was registered (stored in the model)
  void validate() const;                // throws btrf::Error naming the bad field
};

struct BuildProgress {
  std::string stage;         // "forest", "calibration", "keypoints", "sift", "map", "done"
  std::string message;       // a line for a person ("keypoint map: 3 412 keypoints of the keyframes, 2.1 s")
  TrainingProgress training;  // stage "forest": the trainer's own progress
};

struct BuildHooks {
  std::function<void(const BuildProgress&)> progress;
  std::function<bool()> stop;  // true: abandon
};

struct BuildReport {
  TrainingSummary training;
  std::optional<CalibrationReport> calibration;  // empty: the default fit (off, or it failed: calibration_error)
  std::string calibration_error;
  size_t keypoints = 0;
  RgbTrainingSummary sift;
  size_t map_points = 0;
  int64_t map_frames = 0;
  double keypoint_s = 0.0, sift_s = 0.0, map_s = 0.0;
  std::string map_warning;  // the map was built but is too small to refine against
  double seconds = 0.0;
};

// Thrown by the builder when hooks.stop() said so.
struct BuildStopped : Error {
  BuildStopped() : Error("model build stopped") {}
};

// Every stage on `frames` (each with a pose; time order matters for the calibration's folds). A failed
// calibration is not fatal: the model gets the default fit, report->calibration_error says why.
Model buildModel(const std::vector<RgbdFrame>& frames, const ModelRecipe& recipe, const BuildHooks& hooks = {},
                 BuildReport* report = nullptr);

// The stages after the calibration (keypoints, sift, map) on `frames`, into *model (whose forest is replaced by a
// copy that carries the keypoint map): for a forest trained or refilled elsewhere (live learning).
void completeModel(const std::vector<RgbdFrame>& frames, const ModelRecipe& recipe, const BuildHooks& hooks,
                   Model* model, BuildReport* report = nullptr);

}  // namespace btrf
