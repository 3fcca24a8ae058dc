#include "btrf/pipeline/calibration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include "btrf/error.h"
#include "btrf/forest/trainer.h"
#include "btrf/pipeline/rgb_relocalizer.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/rgb/rgb_sfm.h"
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

namespace {

struct Fold {
  size_t begin = 0, end = 0;  // left-out positions [begin, end) of the frame list
};

std::vector<Fold> foldRanges(size_t n, const CalibrationOptions& options) {
  std::vector<Fold> folds;
  for (int block : heldOutBlocks(options)) {
    Fold f{n * block / options.blocks, n * (block + 1) / options.blocks};
    if (f.end - f.begin > static_cast<size_t>(options.run)) {
      f.begin += (f.end - f.begin - options.run) / 2;
      f.end = f.begin + options.run;
    }
    if (f.end - f.begin + 2 > n || f.begin == f.end)
      throw Error("calibration: " + std::to_string(n) + " frames are too few for " + std::to_string(options.blocks) +
                  " blocks (btrf_train --calibration-folds 0 skips the cross-validation)");
    folds.push_back(f);
  }
  return folds;
}

// Relocalizes up to max_frames_per_fold of the fold's frames (evenly spaced) and keeps each pose as a sample.
template <typename Relocalize, typename FrameAt>
int relocalizeFold(const Fold& f, const CalibrationOptions& options, const Relocalize& relocalize,
                   const FrameAt& frame_at, CalibrationReport* report, std::vector<CalibrationSample>* samples) {
  const size_t size = f.end - f.begin;
  const size_t count = std::min<size_t>(size, static_cast<size_t>(options.max_frames_per_fold));
  int poses = 0;
  for (size_t k = 0; k < count; ++k) {
    const RgbdFrame frame = frame_at(f.begin + k * size / count);
    const RelocalizationResult r = relocalize(frame);
    ++report->frames_relocalized;
    if (!r.success || !frame.has_pose) continue;
    samples->push_back({r.gauss_newton_covariance, r.inliers, r.world_from_camera, frame.world_from_camera});
    ++poses;
  }
  return poses;
}

void reportFold(const std::function<void(const std::string&)>& progress, size_t fold, size_t folds, const Fold& f,
                int poses) {
  if (progress)
    progress("fold " + std::to_string(fold + 1) + "/" + std::to_string(folds) + ": frames " + std::to_string(f.begin) +
             "-" + std::to_string(f.end - 1) + " left out, " + std::to_string(poses) + " of " +
             std::to_string(f.end - f.begin) + " relocalized");
}

}  // namespace

CalibrationReport calibrateRgbdByCrossValidation(const std::vector<RgbdFrame>& frames, const TrainingOptions& training,
                                                 const RgbdRelocalizerOptions& relocalizer,
                                                 const CalibrationOptions& options,
                                                 const std::function<void(const std::string&)>& progress) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  CalibrationReport report;
  std::vector<CalibrationSample> samples;
  const std::vector<Fold> folds = foldRanges(frames.size(), options);
  for (size_t fold = 0; fold < folds.size(); ++fold) {
    const Fold& f = folds[fold];
    std::vector<RgbdFrame> train;
    for (size_t i = 0; i < frames.size(); ++i)
      if (i < f.begin || i >= f.end) train.push_back(frames[i]);
    TrainingOptions o = training;
    o.seed = mixSeed(training.seed ^ (0xca1b00u + fold));
    auto forest = std::make_shared<Forest>(trainForest(train, o));
    forest->setPoseCalibration(PoseCalibration::none());
    const RgbdRelocalizer model(forest, relocalizer);
    const int poses = relocalizeFold(
        f, options, [&](const RgbdFrame& x) { return model.relocalize(x); }, [&](size_t i) { return frames[i]; },
        &report, &samples);
    reportFold(progress, fold, folds.size(), f, poses);
  }
  report.poses = static_cast<int>(samples.size());
  report.calibration = fitPoseCalibration(samples);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

CalibrationReport calibrateRgbByCrossValidation(const Dataset& dataset, const CameraModel& depth_camera,
                                                const RgbTrainingOptions& training,
                                                const RgbRelocalizerOptions& relocalizer,
                                                const CalibrationOptions& options,
                                                const std::function<void(const std::string&)>& progress) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  CalibrationReport report;
  std::vector<CalibrationSample> samples;
  std::vector<size_t> posed;  // the frames with a pose, in order: what the folds cut
  for (size_t i = 0; i < dataset.frames.size(); ++i)
    if (dataset.frames[i].has_pose) posed.push_back(i);
  const std::vector<Fold> folds = foldRanges(posed.size(), options);
  for (size_t fold = 0; fold < folds.size(); ++fold) {
    const Fold& f = folds[fold];
    Dataset train = dataset;
    train.frames.clear();
    for (size_t k = 0; k < posed.size(); ++k)
      if (k < f.begin || k >= f.end) train.frames.push_back(dataset.frames[posed[k]]);
    RgbTrainingOptions o = training;
    o.seed = mixSeed(training.seed ^ (0xca1b00u + fold));
    auto forest =
        std::make_shared<RgbForest>(trainRgbForest(rgbSamplesFromDataset(train, depth_camera, o), dataset.camera, o));
    forest->setPoseCalibration(PoseCalibration::none());
    const RgbRelocalizer model(forest, relocalizer);
    const int poses = relocalizeFold(
        f, options, [&](const RgbdFrame& x) { return model.relocalize(x); },
        [&](size_t k) {
          FrameRecord record = dataset.frames[posed[k]];
          record.depth_path.clear();  // RGB only at query time
          Dataset one = dataset;
          one.frames = {record};
          return one.load(0);
        },
        &report, &samples);
    reportFold(progress, fold, folds.size(), f, poses);
  }
  report.poses = static_cast<int>(samples.size());
  report.calibration = fitPoseCalibration(samples);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

}  // namespace btrf
