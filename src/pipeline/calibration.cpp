#include "btrf/pipeline/calibration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include "btrf/error.h"
#include "btrf/forest/trainer.h"
#include "btrf/pipeline/evaluation.h"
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
// The p-th percentile (evaluation.h) of the values; 0 with fewer than kMinCorrectPoses values.
constexpr size_t kMinCorrectPoses = 20;
double percentileOfEnough(const std::vector<double>& values, double p) {
  return values.size() < kMinCorrectPoses ? 0.0 : percentile(values, p);
}
}  // namespace

HeldOutPose heldOutPose(const RgbdFrame& frame, const RelocalizationResult& r) {
  HeldOutPose h;
  h.sample = {r.gauss_newton_covariance, r.inliers, r.world_from_camera, frame.world_from_camera};
  h.inlier_ratio = r.inlier_ratio;
  const FrameEvaluation e = evaluateFrame(frame, r);
  h.correct = e.translation_cm <= 5.0 && e.rotation_deg <= 5.0;
  return h;
}

CalibrationReport calibrationFromHeldOut(const std::vector<HeldOutPose>& poses) {
  CalibrationReport report;
  std::vector<CalibrationSample> samples;
  std::vector<double> correct_ratios, correct_counts;  // inlier ratios and counts of the poses within 5 cm / 5 deg
  for (const HeldOutPose& h : poses) {
    samples.push_back(h.sample);
    if (h.correct) {
      correct_ratios.push_back(h.inlier_ratio);
      correct_counts.push_back(h.sample.inliers);
    }
  }
  report.frames_relocalized = static_cast<int>(poses.size());
  report.poses = static_cast<int>(samples.size());
  report.calibration = fitPoseCalibration(samples);
  report.correct_poses = static_cast<int>(correct_ratios.size());
  report.calibration.fitted_inlier_ratio_p5 = percentileOfEnough(correct_ratios, 5.0);
  report.calibration.fitted_inliers_p5 = percentileOfEnough(correct_counts, 5.0);
  return report;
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

// The folds over n frames: for each, model(fold index, fold) gives the relocalization function of a forest trained
// without the fold's frames, frame_at(i) frame i; up to max_frames_per_fold of the fold's frames (evenly spaced)
// are relocalized and each pose is a sample of the fit.
template <typename MakeModel, typename FrameAt>
CalibrationReport crossValidate(size_t n, const CalibrationOptions& options,
                                const std::function<void(const std::string&)>& progress, const MakeModel& model,
                                const FrameAt& frame_at) {
  options.validate();
  const auto t0 = std::chrono::steady_clock::now();
  CalibrationReport report;
  std::vector<HeldOutPose> held_out;
  const std::vector<Fold> folds = foldRanges(n, options);
  for (size_t fold = 0; fold < folds.size(); ++fold) {
    const Fold& f = folds[fold];
    const auto relocalize = model(fold, f);
    const size_t size = f.end - f.begin;
    const size_t count = std::min<size_t>(size, static_cast<size_t>(options.max_frames_per_fold));
    int poses = 0;
    for (size_t k = 0; k < count; ++k) {
      const RgbdFrame frame = frame_at(f.begin + k * size / count);
      const RelocalizationResult r = relocalize(frame);
      ++report.frames_relocalized;
      if (!r.success || !frame.has_pose) continue;
      held_out.push_back(heldOutPose(frame, r));
      ++poses;
    }
    if (progress)
      progress("fold " + std::to_string(fold + 1) + "/" + std::to_string(folds.size()) + ": frames " +
               std::to_string(f.begin) + "-" + std::to_string(f.end - 1) + " left out, " + std::to_string(poses) +
               " of " + std::to_string(count) + " relocalized");
  }
  const int relocalized = report.frames_relocalized;
  report = calibrationFromHeldOut(held_out);
  report.frames_relocalized = relocalized;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

}  // namespace

CalibrationReport calibrateRgbdByCrossValidation(const std::vector<RgbdFrame>& frames, const TrainingOptions& training,
                                                 const RgbdRelocalizerOptions& relocalizer,
                                                 const CalibrationOptions& options,
                                                 const std::function<void(const std::string&)>& progress) {
  const auto model = [&](size_t fold, const Fold& f) {
    std::vector<RgbdFrame> train;
    for (size_t i = 0; i < frames.size(); ++i)
      if (i < f.begin || i >= f.end) train.push_back(frames[i]);
    TrainingOptions o = training;
    o.seed = mixSeed(training.seed ^ (0xca1b00u + fold));
    auto forest = std::make_shared<Forest>(trainForest(train, o));
    forest->setPoseCalibration(PoseCalibration::none());
    const auto relocalizer_of_fold = std::make_shared<const RgbdRelocalizer>(forest, relocalizer);
    return [relocalizer_of_fold](const RgbdFrame& x) { return relocalizer_of_fold->relocalize(x); };
  };
  return crossValidate(frames.size(), options, progress, model, [&](size_t i) { return frames[i]; });
}

CalibrationReport calibrateRgbByCrossValidation(const Dataset& dataset, const CameraModel& depth_camera,
                                                const RgbTrainingOptions& training,
                                                const RgbRelocalizerOptions& relocalizer,
                                                const CalibrationOptions& options,
                                                const std::function<void(const std::string&)>& progress) {
  std::vector<size_t> posed;  // the frames with a pose, in order: what the folds cut
  for (size_t i = 0; i < dataset.frames.size(); ++i)
    if (dataset.frames[i].has_pose) posed.push_back(i);
  const auto model = [&](size_t fold, const Fold& f) {
    Dataset train = dataset;
    train.frames.clear();
    for (size_t k = 0; k < posed.size(); ++k)
      if (k < f.begin || k >= f.end) train.frames.push_back(dataset.frames[posed[k]]);
    RgbTrainingOptions o = training;
    o.seed = mixSeed(training.seed ^ (0xca1b00u + fold));
    auto forest =
        std::make_shared<RgbForest>(trainRgbForest(rgbSamplesFromDataset(train, depth_camera, o), dataset.camera, o));
    forest->setPoseCalibration(PoseCalibration::none());
    const auto relocalizer_of_fold = std::make_shared<const RgbRelocalizer>(forest, relocalizer);
    return [relocalizer_of_fold](const RgbdFrame& x) { return relocalizer_of_fold->relocalize(x); };
  };
  const auto frame_at = [&](size_t k) {
    Dataset one = dataset;  // RGB only at query time: the depth is not read
    one.frames = {dataset.frames[posed[k]]};
    one.frames.front().depth_path.clear();
    return one.load(0);
  };
  return crossValidate(posed.size(), options, progress, model, frame_at);
}

}  // namespace btrf
