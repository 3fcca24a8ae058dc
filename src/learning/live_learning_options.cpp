#include "btrf/learning/live_learning_options.h"

#include <sstream>
#include <type_traits>

namespace btrf {
namespace {

// A member of LiveLearningOptions as a row's field (a captureless lambda converted to a function pointer).
#define BTRF_LEARNING_FIELD(T, member) \
  LearningOptionSpec::Field(+[](LiveLearningOptions& o) -> T& { return o.member; })

std::vector<LearningOptionSpec> learningRows() {
  return {
      {"learn_keyframe_distance", "m",
       "a learning frame is a keyframe when the camera moved this far since the last keyframe",
       BTRF_LEARNING_FIELD(double, keyframes.distance_m)},
      {"learn_keyframe_angle", "deg",
       "... or turned this much (both 0, the default chosen by cross-validation on training frames "
       "([learning.md](learning.md#learning-live)): every learning frame the worker gets to)",
       BTRF_LEARNING_FIELD(double, keyframes.angle_deg)},
      {"learn_leaves_per_frame", "leaves",
       "changed leaves recomputed after each keyframe at most (the rest before relocalizing starts); 0: all",
       BTRF_LEARNING_FIELD(int, leaves_per_frame)},
      {"learn_swap_period", "s",
       "the refilled forest replaces the relocalizer's at most this often (and always when relocalizing "
       "starts); 0: every keyframe",
       BTRF_LEARNING_FIELD(double, swap_period_s)},
      {"learn_max_keyframes", "",
       "keyframes learnt at most; 0: no limit (memory is bounded by the reservoirs; no frame is stored)",
       BTRF_LEARNING_FIELD(int, max_keyframes)},
      {"learn_reservoir_size", "samples",
       "samples kept per leaf: memory at most leaves x this x 132 B",
       BTRF_LEARNING_FIELD(int, adaptation.reservoir_size)},
      {"learn_pixels_per_frame", "pixels",
       "pixels of each keyframe added to the leaves",
       BTRF_LEARNING_FIELD(int, adaptation.pixels_per_frame)},
      {"learn_retrain", "",
       "background retraining: a forest trained on the kept keyframes in a thread of its own (nice 10), "
       "again whenever they grew by `learn_retrain_growth`; adopted when it relocalizes "
       "`learn_retrain_validation` kept keyframes at least as well as the forest in use, and from then on "
       "the retrained forests are the model",
       BTRF_LEARNING_FIELD(bool, retrain)},
      {"learn_retrain_growth", "",
       "retrain when the keyframes are this many times those of the last training",
       BTRF_LEARNING_FIELD(double, retrain_growth)},
      {"learn_retrain_min_keyframes", "keyframes",
       "the first training waits for this many (without a structure, nothing is relocalized before it)",
       BTRF_LEARNING_FIELD(int, retrain_min_keyframes)},
      {"learn_stored_keyframes", "keyframes",
       "kept for retraining, random replacement beyond (a uniform sample of the run); colour + depth take "
       "2.1 MB each at 640 x 480 (about 530 MB); 0: none, no retraining",
       BTRF_LEARNING_FIELD(int, stored_keyframes)},
      {"learn_retrain_threads", "",
       "OpenMP threads of the training",
       BTRF_LEARNING_FIELD(int, retrain_threads)},
      {"learn_retrain_validation", "keyframes",
       "the newest kept keyframes (at most a third) relocalized by the new and the old forest (within 5 cm "
       "/ 5 deg of their SLAM pose); the poses of the forest kept also fit the model's pose calibration",
       BTRF_LEARNING_FIELD(int, retrain_validation)},
      {"learn_retrain_pixels", "pixels",
       "training pixels per kept keyframe in each retraining (`btrf_train --pixels`); 500 trains twice as "
       "fast and lost 0-7 points on the learning cross-validation recordings "
       "([learning.md](learning.md#a-live-model-is-a-complete-model))",
       BTRF_LEARNING_FIELD(int, retrain_pixels)},
      {"learn_retrain_samples", "pixels",
       "a retraining's training pixels in all, at most (each kept keyframe's share shrinks as they grow, "
       "`learn_retrain_pixels` at most, 50 at least), so that a training takes about the same time however "
       "many keyframes; 0: no cap. Off: on the learning cross-validation recordings 20000 did not beat it "
       "([learning.md](learning.md#measured-every-lost-frame-evaluated))",
       BTRF_LEARNING_FIELD(int, retrain_samples)},
      {"learn_keypoint_map", "",
       "the map thread also keeps the keyframes' keypoint map (SIFT once per keyframe 5 cm or 5 deg from "
       "the last; the far-view keypoint stage of an offline model); off by default: at 30 Hz on 2 cores its "
       "SIFT and the keypoint stage left 57 % of the lost frames evaluated, against 91 % without "
       "([learning.md](learning.md#a-live-model-is-a-complete-model))",
       BTRF_LEARNING_FIELD(bool, keypoint_map)},
      {"learn_map_voxel", "m",
       "the map of every keyframe, voxel-filtered to this, rebuilt in a thread of its own (nice 10): the "
       "verifier and the refinement score against it and `~map_cloud` shows it as it grows; 0: no map (the "
       "live model's poses are then the forest's, unverified)",
       BTRF_LEARNING_FIELD(double, map_voxel_m)},
      {"learn_map_growth", "",
       "the map is rebuilt when the keyframes are this many times those of the last map, and when learning "
       "stops (a frame without a SLAM pose, `~relocalize`)",
       BTRF_LEARNING_FIELD(double, map_growth)},
      {"learn_calibration_samples", "poses",
       "held-out poses (of every retraining's validation) pooled for the fit of the pose calibration, which "
       "is never more confident than the structure's calibration or the default fit; until 5 are there the "
       "model has that one",
       BTRF_LEARNING_FIELD(int, calibration_samples)},
      {"learn_calibration_gap", "keyframes",
       "between the held-out keyframes and the training ones: left out of the comparison's refill (and put "
       "back after), so that the held-out views lie some way off the training path",
       BTRF_LEARNING_FIELD(int, calibration_gap)},
  };
}

#undef BTRF_LEARNING_FIELD

}  // namespace

const char* LearningOptionSpec::typeName() const {
  switch (field.index()) {
    case 0:
      return "int";
    case 1:
      return "double";
    default:
      return "bool";
  }
}

std::string LearningOptionSpec::format(const LiveLearningOptions& o) const {
  LiveLearningOptions copy = o;  // the fields are reached through a non-const accessor
  std::ostringstream out;
  std::visit(
      [&](auto get) {
        const auto v = get(copy);
        if constexpr (std::is_same_v<std::decay_t<decltype(v)>, bool>)
          out << (v ? "true" : "false");
        else
          out << v;
      },
      field);
  return out.str();
}

const std::vector<LearningOptionSpec>& learningOptionsTable() {
  static const std::vector<LearningOptionSpec> rows = learningRows();
  return rows;
}

std::string describeLearningOptions(const LiveLearningOptions& options) {
  std::ostringstream out;
  bool first = true;
  for (const LearningOptionSpec& spec : learningOptionsTable()) {
    out << (first ? "" : ", ") << spec.name << " " << spec.format(options);
    first = false;
  }
  return out.str();
}

bool sameLearningOptions(const LiveLearningOptions& a, const LiveLearningOptions& b) {
  for (const LearningOptionSpec& spec : learningOptionsTable())
    if (spec.format(a) != spec.format(b)) return false;
  return true;
}

}  // namespace btrf
