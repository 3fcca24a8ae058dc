#pragma once
// The nodelet's live learning (~learn), in two parts (docs/learning.md, "Learning live"):
// - leaf refilling: a LeafAdapter over a structure's split nodes, fed with keyframes chosen by motion
//   (KeyframeSelector) from the frames whose SLAM pose is known; usable from the first keyframe;
// - background retraining: the keyframes are also kept (at most learn_stored_keyframes, random replacement
//   beyond), and a thread of its own trains a new structure on them whenever their number has grown by
//   learn_retrain_growth since the last training, holding out the newest learn_retrain_validation keyframes.
//   The new structure and the one in use are both refilled from the same kept keyframes and relocalize the
//   held-out ones; when the new one does at least as well it is adopted: its adapter (refilled from every kept
//   keyframe, the held-out ones and those that arrived meanwhile too) replaces the one in use and its forest is
//   handed over (Installer). Without a structure the first forest is trained from the first
//   learn_retrain_min_keyframes keyframes and adopted as it is.
// Thread-safe (one lock for the state; training and validation run outside it).
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Core>

#include "btrf/dataset/keyframes.h"
#include "btrf/forest/leaf_adaptation.h"
#include "btrf/pipeline/rgbd_options.h"
#include "btrf/ros/node_options.h"

namespace btrf {
namespace ros {

class LiveLearner {
 public:
  struct Status {
    LeafAdaptationStats adapter;    // all zero without a structure
    bool has_structure = false;     // a structure to refill (given, or retrained)
    int64_t keyframes = 0;          // keyframes added since the start or the last reset
    int64_t stored_keyframes = 0;   // kept for retraining
    int64_t stored_bytes = 0;       // their images
    int64_t swaps = 0;              // forests handed to the model slot (refilled and retrained)
    double last_swap_age_s = -1.0;  // -1: none yet
    bool capped = false;            // learn_max_keyframes reached
    int64_t retrains = 0;           // trainings finished
    int64_t retrains_adopted = 0;   // of which handed over
    bool retraining = false;        // a training is running
    bool retrained_in_use = false;  // the structure in use is a retrained one
    double last_retrain_s = -1.0;   // how long the last training (and its validation) took; -1: none
    double last_retrain_age_s = -1.0;
    std::string last_retrain;       // what the last training gave (keyframes, validation, adopted or not)
  };

  // A retrained structure ready for the model slot. The installer (called from the training thread with this
  // learner) must call commit() with it, under whatever lock keeps it from racing the slot's other writers, and
  // install the forest commit() returns (null: not adopted, adapter null, or a reset happened meanwhile). It is
  // called after every training, adopted or not (message says which).
  struct Retrained {
    uint64_t generation = 0;
    std::string message;
    std::shared_ptr<LeafAdapter> adapter;  // over the new structure, refilled from the kept keyframes
    int64_t refilled_until = 0;            // keyframes numbered below this are in adapter
  };
  using Installer = std::function<void(LiveLearner&, const Retrained&)>;

  // structure: an RGB-D forest whose leaves are dropped; null: none (the first forest comes from retraining).
  // relocalizer: the options of the validation relocalizations (threads: learn_retrain_threads). installer may
  // be empty when learn_retrain is false. Throws btrf::Error for bad options, or without a structure and
  // retraining off.
  LiveLearner(const Forest* structure, const NodeOptions& options, const RgbdRelocalizerOptions& relocalizer,
              Installer installer);
  ~LiveLearner();  // stop()
  // Stops the training thread (a running training is abandoned at its next tree level; an installer call under
  // way finishes first) and waits for it. No training starts after it. Idempotent.
  void stop();
  LiveLearner(const LiveLearner&) = delete;
  LiveLearner& operator=(const LiveLearner&) = delete;

  // A frame with its model_from_camera pose: added when it is a keyframe (and the cap is not reached), then up
  // to learn_leaves_per_frame changed leaves are recomputed. Returns the refilled forest when it is due for the
  // model slot (learn_swap_period), null otherwise. Throws btrf::Error
  // for a bad frame or pose. The frame is made (make_frame) only for a keyframe.
  std::shared_ptr<const Forest> addFrame(const std::function<RgbdFrame()>& make_frame,
                                         const Eigen::Matrix4d& model_from_camera, bool* keyframe);
  // Every changed leaf recomputed; the refilled forest when something changed since the last one handed out
  // else null.
  std::shared_ptr<const Forest> flush();
  // The refilled forest as it is now (for ~save_model); throws btrf::Error when there is none yet.
  Forest snapshot();
  // Leaves emptied, keyframes forgotten (a running training is discarded); the structure stays (the given one,
  // or the last retrained one). Returns the forest for the model slot: the empty refillable one, or null while
  // there is no structure.
  std::shared_ptr<const Forest> reset();
  // See Retrained.
  std::shared_ptr<const Forest> commit(const Retrained& retrained);
  Status status() const;

 private:
  std::shared_ptr<const Forest> handOut();  // under mutex_
  void store(RgbdFrame frame);              // under mutex_
  void retrainLoop();
  bool retrainDue() const;                  // under mutex_

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  const NodeOptions options_;
  RgbdRelocalizerOptions relocalizer_;
  Installer installer_;
  std::shared_ptr<LeafAdapter> adapter_;  // null without a structure (shared: a Retrained hands one over)
  KeyframeSelector keyframes_;
  int64_t keyframe_count_ = 0, swaps_ = 0;
  bool changed_since_swap_ = false;
  std::optional<std::chrono::steady_clock::time_point> last_swap_;

  // Retraining.
  struct Stored {
    RgbdFrame frame;
    int64_t index = 0;  // keyframe number (time order)
  };
  std::vector<Stored> stored_;
  std::mt19937_64 rng_{7};
  int64_t trained_on_ = 0;   // keyframe_count_ at the start of the last training
  uint64_t generation_ = 0;  // bumped by reset(): a training started before is not committed
  bool stop_ = false, retraining_ = false, retrained_in_use_ = false;
  std::shared_ptr<const Forest> in_use_;  // the last forest handed out or committed
  int64_t retrains_ = 0, adopted_ = 0;
  double last_retrain_s_ = -1.0;
  std::optional<std::chrono::steady_clock::time_point> last_retrain_end_;
  std::string last_retrain_;
  std::thread thread_;
};

}  // namespace ros
}  // namespace btrf
