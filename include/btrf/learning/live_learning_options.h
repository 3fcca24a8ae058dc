#pragma once
// The live learner's options (learning/live_learner.h), alone: the node's options hold them, and what includes
// those needs neither the learner, nor the model, nor PCL.
#include <string>
#include <variant>
#include <vector>

#include "btrf/dataset/keyframes.h"
#include "btrf/forest/leaf_adaptation_options.h"

namespace btrf {

// The node's learn_* parameters (docs/ros.md), one field each: keyframes and adaptation are what the
// KeyframeSelector and the LeafAdapter take, as they are.
struct LiveLearningOptions {
  KeyframeOptions keyframes{0.0, 0.0};  // learn_keyframe_distance, learn_keyframe_angle (both 0: every frame)
  LeafAdaptationOptions adaptation = defaultAdaptation();  // learn_reservoir_size, learn_pixels_per_frame
  int leaves_per_frame = 20000;    // learn_leaves_per_frame: leaves recomputed after each keyframe; 0: all changed
  double swap_period_s = 1.0;      // learn_swap_period: the refilled model replaces the one in use at most this often
  int max_keyframes = 0;           // learn_max_keyframes: keyframes added at most; 0: no limit
  bool retrain = true;             // learn_retrain
  double retrain_growth = 1.5;     // learn_retrain_growth: retrain when the keyframes are this many times the last
  int retrain_min_keyframes = 3;   // learn_retrain_min_keyframes: the first training waits for this many
  int stored_keyframes = 250;      // learn_stored_keyframes: kept for retraining (2.1 MB each at 640 x 480); 0: none
  int retrain_threads = 1;         // learn_retrain_threads: the training thread's OpenMP threads (lower priority)
  int retrain_validation = 10;     // learn_retrain_validation: kept keyframes relocalized by the old and new forest
  int retrain_pixels = 1000;       // learn_retrain_pixels: training pixels per keyframe (btrf_train --pixels)
  // learn_retrain_samples: a retraining's training pixels in all, at most (each keyframe's share shrinks as they
  // grow, retrain_pixels at most), so that a training takes about the same time however many keyframes; 0: no cap.
  int retrain_samples = 0;
  // learn_keypoint_map: the map thread keeps the keyframes' keypoint map. Off by default: at 30 Hz on 2 cores its
  // SIFT (and the keypoint stage it enables) left 57 % of the lost frames evaluated against 91 % (docs/learning.md).
  bool keypoint_map = false;
  double map_voxel_m = 0.02;       // learn_map_voxel: every keyframe's map cloud (0: none: no verifier, no refinement)
  double map_growth = 1.2;         // learn_map_growth: the map is rebuilt when the keyframes grew this many times
  int calibration_samples = 200;   // learn_calibration_samples: held-out poses pooled for the calibration fit
  int calibration_gap = 20;        // learn_calibration_gap: keyframes between the held-out and the training ones
  void validate() const;           // throws btrf::Error naming the parameter

  static LeafAdaptationOptions defaultAdaptation() {
    LeafAdaptationOptions a;
    a.reservoir_size = 64;
    a.pixels_per_frame = 1000;
    a.threads = 1;  // the worker's thread: relocalization keeps the other cores
    return a;
  }
};

// The learner's options table: one row per field of LiveLearningOptions, with its ROS parameter (learn_*), unit and
// documentation. The node's parameter reader, the check of config/relocalizer.yaml's defaults, docs/ros.md's
// learning rows (a unit test compares them) and the node's "learning options: ..." log line all come from it.
// Defaults are the struct's in-class values. To add a field: the member with its default, one row in
// src/learning/live_learning_options.cpp, a line in config/relocalizer.yaml, its check in validate().
struct LearningOptionSpec {
  using Field = std::variant<int& (*)(LiveLearningOptions&), double& (*)(LiveLearningOptions&),
                             bool& (*)(LiveLearningOptions&)>;
  const char* name;  // the ROS parameter
  const char* unit;
  const char* doc;
  Field field;
  const char* typeName() const;                             // "int", "double", "bool"
  std::string format(const LiveLearningOptions& o) const;  // "1000", "0.02", "true"
};
const std::vector<LearningOptionSpec>& learningOptionsTable();
// "learn_keyframe_distance 0, learn_keyframe_angle 0, ...": every row with its value (the log line).
std::string describeLearningOptions(const LiveLearningOptions& options);
// True when every row has the same value in a and b.
bool sameLearningOptions(const LiveLearningOptions& a, const LiveLearningOptions& b);

}  // namespace btrf
