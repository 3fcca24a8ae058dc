#pragma once
// The nodelet's live learning (~learn): a LeafAdapter over a structure's split nodes, fed with keyframes chosen
// by motion (KeyframeSelector) from the frames whose SLAM pose is known. Only the reservoirs are kept (no frame
// is stored): LeafAdaptationOptions::reservoir_size x leaves x LeafAdapter::kBytesPerSample at most.
// Thread-safe (one lock): the worker adds keyframes, the services save and reset.
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "btrf/dataset/keyframes.h"
#include "btrf/forest/leaf_adaptation.h"
#include "btrf/ros/node_options.h"

namespace btrf {
namespace ros {

class LiveLearner {
 public:
  struct Status {
    LeafAdaptationStats adapter;
    int64_t keyframes = 0;      // keyframes added since the start or the last reset
    int64_t swaps = 0;          // forests handed to the model slot
    double last_swap_age_s = -1.0;  // -1: none yet
    bool capped = false;        // learn_max_keyframes reached
  };

  // structure: an RGB-D forest (its leaves are dropped). Throws btrf::Error for bad options.
  LiveLearner(const Forest& structure, const NodeOptions& options);

  // A frame with its model_from_camera pose: added when it is a keyframe (and the cap is not reached), then up
  // to learn_leaves_per_frame changed leaves are recomputed. Returns the refilled forest when it is due for the
  // model slot (learn_swap_period), null otherwise. Throws btrf::Error for a bad frame or pose.
  // The frame is made (make_frame) only for a keyframe: the other learning frames cost a pose comparison.
  std::shared_ptr<const Forest> addFrame(const std::function<RgbdFrame()>& make_frame,
                                         const Eigen::Matrix4d& model_from_camera, bool* keyframe);
  // Every changed leaf recomputed; the forest when something changed since the last one handed out, else null.
  std::shared_ptr<const Forest> flush();
  // Every changed leaf recomputed; the forest as it is now (for ~save_model).
  Forest snapshot();
  // Leaves emptied, keyframe reference forgotten; returns the empty forest (for the model slot).
  std::shared_ptr<const Forest> reset();
  Status status() const;

 private:
  std::shared_ptr<const Forest> handOut();  // under mutex_

  mutable std::mutex mutex_;
  const NodeOptions options_;
  LeafAdapter adapter_;
  KeyframeSelector keyframes_;
  int64_t keyframe_count_ = 0, swaps_ = 0;
  bool changed_since_swap_ = false;
  std::optional<std::chrono::steady_clock::time_point> last_swap_;
};

}  // namespace ros
}  // namespace btrf
