#pragma once
#include <cstdint>

#include "btrf/forest/features.h"

namespace btrf {

// Virtual views of each training frame from cameras rotated about its centre (forest/view_augmentation.h).
struct ViewAugmentationOptions {
  int views = 0;           // virtual views per training frame (0: none; the training's samples grow by 1 + views)
  double roll_deg = 20.0;  // rotation about the optical axis, uniform in [-roll_deg, roll_deg]
  double tilt_deg = 10.0;  // about the camera's x and y axes, each uniform in [-tilt_deg, tilt_deg]
  void validate() const;   // throws btrf::Error
};

// Training parameters; defaults are the paper's (T = 5, 500 frames per tree, depth 25) where it gives them, except
// for the pixels per frame: 1000 instead of 5000, as accurate on 7-Scenes redkitchen (97.2 % within 5 cm / 5 deg
// either way at N_max 16) with a model 12x smaller and training 7x faster (README, Performance).
struct TrainingOptions {
  int num_trees = 5;
  int frames_per_tree = 500;    // capped by the number of training frames
  int pixels_per_frame = 1000;  // with valid depth (the paper: 5000)
  int max_depth = 25;           // root has depth 0
  int balance_depth = 8;        // L_max: nodes at depth < L_max use the sample-balance objective (0: UBRF)
  int num_features = 32;        // candidate features per node
  int num_thresholds = 16;      // candidate thresholds per feature
  int min_samples_leaf = 16;    // a split must leave at least this many samples on each side
  double min_spread_m = 0.01;   // no split when sqrt(V(S)) is below this
  float max_offset_pm = 130.f;  // feature offsets uniform in [-max, max] pixel-metres
  // Leaf position: the mean of the samples (0), or the densest mode found by mean shift with a flat kernel of
  // this radius (metres), which ignores minority clusters that a mean would be pulled towards.
  double leaf_mode_radius_m = 0.05;
  uint64_t seed = 1;
  int threads = 0;  // 0: all; the model does not depend on it
  WhtOptions wht;
  // Off by default: on the far-view cross-validation fold 1 view per frame placed 85 -> 97 % within 5 cm / 5 deg,
  // but neither test list gained (docs/results.md, "View augmentation"). Not stored in the model file.
  ViewAugmentationOptions augmentation;

  void validate() const;  // throws btrf::Error naming the bad field
};

}  // namespace btrf
