#pragma once
// The pose calibration of a model, fitted by cross-validation on its own training frames (the default of
// btrf_train): the frames, in their order, are cut into contiguous blocks; in turn, in some of the blocks, a run of
// consecutive frames at the block's centre is left out, a forest with the same options is trained on all the
// other frames and relocalizes the left-out run, and the calibration of geometry/pose_uncertainty.h is fitted to
// those relocalizations (their NEES against the frames' poses). The 5th percentile of the inlier ratio of the
// left-out poses within 5 cm / 5 deg is recorded too (fitted_inlier_ratio_p5), and of their inlier count
// (fitted_inliers_p5); both 0 with fewer than 20 such poses.
// A run, not every other frame: the frames of one recording next to a training frame are nearly the same image,
// and a relocalizer is asked about views some way from the training ones. A run of 40 frames puts the left-out
// views 1 to 20 frames from the nearest training frame, as the 7-Scenes interleaved split's test frames are 1 to
// 25 from theirs (docs/method.md, "Pose covariance": why not a whole block).
#include <functional>
#include <string>
#include <vector>

#include "btrf/dataset/dataset.h"
#include "btrf/forest/training_options.h"
#include "btrf/geometry/frame.h"
#include "btrf/geometry/pose_uncertainty.h"
#include "btrf/pipeline/result.h"
#include "btrf/pipeline/rgb_options.h"
#include "btrf/pipeline/rgbd_options.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

struct CalibrationOptions {
  int blocks = 5;                // contiguous blocks the training frames are cut into
  int folds = 3;                 // blocks that give a fold, spread evenly over the recording (0: no cross-validation)
  int run = 40;                  // frames left out at the centre of a fold's block (at least the block: all of it)
  int max_frames_per_fold = 60;  // left-out frames relocalized per fold, evenly spaced
  void validate() const;
  // btrf_train --mode rgb's defaults: every block a fold, and runs of 48 frames. The left-out frames then lie 1 to
  // 24 frames from the nearest training frame, as the interleaved split's test frames lie 1 to 25 from theirs. PnP
  // errors grow with that distance faster than Kabsch's: runs of 40 and 3 folds fitted a covariance that was
  // right on the folds and too confident on the farther views (docs/method.md, "RGB-only models").
  static CalibrationOptions rgb() {
    CalibrationOptions o;
    o.folds = 5;
    o.run = 48;
    return o;
  }
};

struct CalibrationReport {
  PoseCalibration calibration;
  int frames_relocalized = 0;  // left-out frames, all folds
  int poses = 0;               // of those, relocalized (the fit's samples)
  int correct_poses = 0;       // of those, within 5 cm / 5 deg (calibration.fitted_inlier_ratio_p5 is theirs)
  double seconds = 0.0;
};

// One held-out relocalization with a pose: the fit's sample, its inlier ratio, and whether it was within 5 cm / 5 deg.
struct HeldOutPose {
  CalibrationSample sample;
  double inlier_ratio = 0.0;
  bool correct = false;
};
// r: a successful relocalization of `frame` (which has a pose) by a model that did not train on it.
HeldOutPose heldOutPose(const RgbdFrame& frame, const RelocalizationResult& r);
// The calibration fitted on held-out poses (crossValidate's fit; live learning's on the keyframes each retraining
// holds out), with the acceptance bars' percentiles when 20 or more were right. Throws btrf::Error with fewer than 5.
CalibrationReport calibrationFromHeldOut(const std::vector<HeldOutPose>& poses);

// The indices of the blocks left out, in order (folds of blocks, evenly spread: 2 of 5 are blocks 1 and 3).
std::vector<int> heldOutBlocks(const CalibrationOptions& options);

// Fits the calibration of an RGB-D model trained on `frames` with `training`, relocalizing with `relocalizer`.
// progress(message) after each fold. Throws btrf::Error when the folds give fewer than 5 poses or a block
// is too small to train on. The folds have no map: their poses are the forest's (and the keypoint stage's), not
// refined, and a refined pose keeps that covariance (RgbdRelocalizer::runMapRefinement).
CalibrationReport calibrateRgbdByCrossValidation(const std::vector<RgbdFrame>& frames, const TrainingOptions& training,
                                                 const RgbdRelocalizerOptions& relocalizer,
                                                 const CalibrationOptions& options,
                                                 const std::function<void(const std::string&)>& progress = {});

// The same for an RGB-only model: the folds cut the dataset's frames with a pose, each fold's forest is trained from
// the other frames' SIFT samples (rgbSamplesFromDataset with depth_camera) and relocalizes the left-out frames from
// their colour alone, with the dataset's camera.
CalibrationReport calibrateRgbByCrossValidation(const Dataset& dataset, const CameraModel& depth_camera,
                                                const RgbTrainingOptions& training,
                                                const RgbRelocalizerOptions& relocalizer,
                                                const CalibrationOptions& options,
                                                const std::function<void(const std::string&)>& progress = {});

}  // namespace btrf
