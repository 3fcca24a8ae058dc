#include "btrf/learning/model_builder.h"

#include <chrono>
#include <cstdio>
#include <sstream>

#include "btrf/error.h"
#include "btrf/map/map_refinement.h"
#include "btrf/rgb/label_triangulation.h"
#include "btrf/rgb/rgb_sfm.h"

namespace btrf {
namespace {

double elapsedSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

void checkStop(const BuildHooks& hooks) {
  if (hooks.stop && hooks.stop()) throw BuildStopped();
}

void say(const BuildHooks& hooks, const std::string& stage, const std::string& message) {
  if (!hooks.progress) return;
  BuildProgress p;
  p.stage = stage;
  p.message = message;
  hooks.progress(p);
}

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

}  // namespace

void ModelRecipe::validate() const {
  training.validate();
  if (calibration.folds > 0) calibration.validate();
  relocalizer.validate();
  if (keypoint_map) keypoints.validate();
  if (sift_forest) sift.validate();
  if (map.voxel_m != 0.0) map.validate();
}

void completeModel(const std::vector<RgbdFrame>& frames, const ModelRecipe& recipe, const BuildHooks& hooks,
                   Model* model, BuildReport* report) {
  if (!model->forest) throw Error("completeModel: the model has no forest");
  BuildReport local;
  BuildReport& out = report ? *report : local;
  Forest forest = *model->forest;
  if (recipe.keypoint_map) {
    checkStop(hooks);
    const auto t0 = std::chrono::steady_clock::now();
    KeypointMap map = buildKeypointMap(frames, recipe.keypoints, [&](size_t, size_t) { checkStop(hooks); });
    out.keypoints = map.size();
    out.keypoint_s = elapsedSince(t0);
    say(hooks, "keypoints",
        "keypoint map: " + std::to_string(map.size()) + " keypoints of the keyframes, " + fixed(elapsedSince(t0), 1) +
            " s");
    auto shared = std::make_shared<const KeypointMap>(std::move(map));
    model->matcher = shared->size() > 0 ? std::make_shared<const KeypointMatcher>(shared) : nullptr;
    forest.setKeypointMap(shared);
  } else {
    forest.setKeypointMap(nullptr);
    model->matcher.reset();
  }
  if (recipe.sift_forest) {
    checkStop(hooks);
    const auto t0 = std::chrono::steady_clock::now();
    RgbTrainingOptions ro = recipe.sift;
    ro.seed = recipe.training.seed;
    ro.threads = recipe.training.threads;
    ro.validate();
    LabelTriangulationStats triangulation;
    const RgbSampleSet samples = rgbSamplesFromFrames(frames, ro, &triangulation);
    say(hooks, "sift",
        "SIFT forest: " + std::to_string(samples.keypoints) + " keypoints of " + std::to_string(frames.size()) +
            " frames, " + std::to_string(samples.world.size()) + " with depth, " + fixed(elapsedSince(t0), 1) + " s");
    checkStop(hooks);
    model->sift = std::make_shared<const RgbForest>(trainRgbForest(samples, frames.front().camera, ro, &out.sift));
    out.sift_s = elapsedSince(t0);
  }
  if (recipe.map.voxel_m != 0.0) {
    checkStop(hooks);
    const auto t0 = std::chrono::steady_clock::now();
    MapCloudBuilder builder(recipe.map);
    for (const RgbdFrame& f : frames) {
      if (!f.has_pose) continue;
      builder.add(f, f.world_from_camera);
    }
    auto cloud = std::make_shared<const MapCloud>(builder.cloud());
    checkStop(hooks);
    std::shared_ptr<const MapNormals> normals;
    std::string why;
    model->refiner = cloud->empty() ? nullptr : makeMapRefiner(*cloud, &normals, &why);
    if (!model->refiner) out.map_warning = why.empty() ? std::string("no point") : why;
    model->map = cloud;
    model->normals = normals;
    out.map_points = cloud->size();
    out.map_frames = builder.frames();
    out.map_s = elapsedSince(t0);
    say(hooks, "map",
        "map: " + std::to_string(cloud->size()) + " points (voxel " + fixed(recipe.map.voxel_m, 3) + " m) from " +
            std::to_string(builder.frames()) + " frames, " + fixed(elapsedSince(t0), 1) + " s" +
            (out.map_warning.empty() ? "" : " (not refined against: " + out.map_warning + ")"));
  }
  model->forest = std::make_shared<const Forest>(std::move(forest));
}

Model buildModel(const std::vector<RgbdFrame>& frames, const ModelRecipe& recipe, const BuildHooks& hooks,
                 BuildReport* report) {
  recipe.validate();
  if (frames.empty()) throw Error("buildModel: no frame with a pose");
  const auto t0 = std::chrono::steady_clock::now();
  BuildReport local;
  BuildReport& out = report ? *report : local;
  checkStop(hooks);
  Forest forest = trainForest(
      frames, recipe.training,
      [&](const TrainingProgress& p) {
        checkStop(hooks);
        if (!hooks.progress) return;
        BuildProgress b;
        b.stage = "forest";
        b.training = p;
        hooks.progress(b);
      },
      &out.training);
  forest.setPoseCalibration(PoseCalibration::defaultFit());
  if (recipe.calibration.folds > 0) {
    try {
      out.calibration = calibrateRgbdByCrossValidation(frames, recipe.training, recipe.relocalizer, recipe.calibration,
                                                       [&](const std::string& m) {
                                                         say(hooks, "calibration", "calibration " + m);
                                                         checkStop(hooks);
                                                       });
      forest.setPoseCalibration(out.calibration->calibration);
    } catch (const BuildStopped&) {
      throw;
    } catch (const Error& e) {
      out.calibration_error = e.what();
      out.calibration.reset();
    }
  }
  forest.setDepthRegistration(recipe.depth_registration);
  Model model;
  model.forest = std::make_shared<const Forest>(std::move(forest));
  completeModel(frames, recipe, hooks, &model, &out);
  out.seconds = elapsedSince(t0);
  say(hooks, "done", "model built in " + fixed(out.seconds, 1) + " s: " + model.describe());
  return model;
}

}  // namespace btrf
