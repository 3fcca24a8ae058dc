#include "btrf/pipeline/calibration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include "btrf/error.h"
#include "btrf/forest/trainer.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/util/seed.h"

namespace btrf {

void CalibrationOptions::validate() const {
  if (blocks < 2) throw Error("calibration: blocks must be at least 2");
  if (folds < 0 || folds > blocks) throw Error("calibration: folds must be between 0 and blocks");
  if (run < 1) throw Error("calibration: run must be at least 1");
  if (max_frames_per_fold < 1) throw Error("calibration: max_frames_per_fold must be at least 1");
}

std::vector<int> heldOutBlocks(const CalibrationOptions& options) {
  std::vector<int> out;
  for (int i = 0; i < options.folds; ++i) {
    const double centre = (i + 0.5) * options.blocks / options.folds - 0.5;
    const int b = std::clamp(static_cast<int>(std::lround(centre)), 0, options.blocks - 1);
    if (out.empty() || out.back() != b) out.push_back(b);
  }
  return out;
}

CalibrationReport calibrateRgbdByCrossValidation(const std::vector<RgbdFrame>& frames, const TrainingOptions& training,
                                                 const RgbdRelocalizerOptions& relocalizer,
                                                 const CalibrationOptions& options,
                                                 const std::function<void(const std::string&)>& progress) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  CalibrationReport report;
  std::vector<CalibrationSample> samples;
  const size_t n = frames.size();
  const std::vector<int> held_out = heldOutBlocks(options);
  for (size_t fold = 0; fold < held_out.size(); ++fold) {
    size_t begin = n * held_out[fold] / options.blocks, end = n * (held_out[fold] + 1) / options.blocks;
    if (end - begin > static_cast<size_t>(options.run)) {
      begin += (end - begin - options.run) / 2;
      end = begin + options.run;
    }
    std::vector<RgbdFrame> train, test;
    for (size_t i = 0; i < n; ++i) (i >= begin && i < end ? test : train).push_back(frames[i]);
    if (train.size() < 2 || test.empty())
      throw Error("calibration: " + std::to_string(n) + " frames are too few for " + std::to_string(options.blocks) +
                  " blocks (btrf_train --calibration-folds 0 skips the cross-validation)");
    TrainingOptions o = training;
    o.seed = mixSeed(training.seed ^ (0xca1b00u + fold));
    auto forest = std::make_shared<Forest>(trainForest(train, o));
    forest->setPoseCalibration(PoseCalibration::none());
    const RgbdRelocalizer model(forest, relocalizer);
    const size_t count = std::min<size_t>(test.size(), static_cast<size_t>(options.max_frames_per_fold));
    int poses = 0;
    for (size_t k = 0; k < count; ++k) {
      const RgbdFrame& f = test[k * test.size() / count];
      const RelocalizationResult r = model.relocalize(f);
      ++report.frames_relocalized;
      if (!r.success || !f.has_pose) continue;
      samples.push_back({r.gauss_newton_covariance, r.inliers, r.world_from_camera, f.world_from_camera});
      ++poses;
    }
    if (progress)
      progress("fold " + std::to_string(fold + 1) + "/" + std::to_string(held_out.size()) + ": frames " +
               std::to_string(begin) + "-" + std::to_string(end - 1) + " left out, " + std::to_string(poses) + " of " +
               std::to_string(count) + " relocalized");
  }
  report.poses = static_cast<int>(samples.size());
  report.calibration = fitPoseCalibration(samples);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

}  // namespace btrf
