#include "live_learner.h"

namespace btrf {
namespace ros {
namespace {

LeafAdaptationOptions adaptationOptions(const NodeOptions& o) {
  LeafAdaptationOptions a;
  a.reservoir_size = o.learn_reservoir_size;
  a.pixels_per_frame = o.learn_pixels_per_frame;
  a.threads = 1;  // the worker's thread: relocalization keeps the other cores
  a.validate();
  return a;
}

KeyframeOptions keyframeOptions(const NodeOptions& o) {
  KeyframeOptions k;
  k.distance_m = o.learn_keyframe_distance;
  k.angle_deg = o.learn_keyframe_angle;
  k.validate();
  return k;
}

}  // namespace

LiveLearner::LiveLearner(const Forest& structure, const NodeOptions& options)
    : options_(options), adapter_(structure, adaptationOptions(options)), keyframes_(keyframeOptions(options)) {}

std::shared_ptr<const Forest> LiveLearner::addFrame(const std::function<RgbdFrame()>& make_frame,
                                                    const Eigen::Matrix4d& model_from_camera, bool* keyframe) {
  std::lock_guard<std::mutex> lock(mutex_);
  *keyframe = false;
  const bool capped = options_.learn_max_keyframes > 0 && keyframe_count_ >= options_.learn_max_keyframes;
  if (!capped && keyframes_.accept(model_from_camera)) {
    try {
      adapter_.addFrame(make_frame(), model_from_camera);
    } catch (...) {
      keyframes_.reset();  // the frame was not learnt: the next one is a keyframe
      throw;
    }
    adapter_.updateLeaves(options_.learn_leaves_per_frame);  // 0: every changed leaf
    ++keyframe_count_;
    changed_since_swap_ = true;
    *keyframe = true;
  }
  if (!changed_since_swap_) return nullptr;
  const auto now = std::chrono::steady_clock::now();
  if (last_swap_ && std::chrono::duration<double>(now - *last_swap_).count() < options_.learn_swap_period)
    return nullptr;
  return handOut();
}

std::shared_ptr<const Forest> LiveLearner::flush() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (adapter_.stats().leaves_dirty > 0) {
    adapter_.updateLeaves(0);
    changed_since_swap_ = true;
  }
  if (!changed_since_swap_) return nullptr;
  return handOut();
}

Forest LiveLearner::snapshot() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (adapter_.stats().leaves_dirty > 0) {
    adapter_.updateLeaves(0);
    changed_since_swap_ = true;
  }
  return adapter_.forest();
}

std::shared_ptr<const Forest> LiveLearner::reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  adapter_.reset();
  keyframes_.reset();
  keyframe_count_ = 0;
  changed_since_swap_ = false;
  last_swap_.reset();  // the first keyframe after a reset is swapped in at once
  return std::make_shared<const Forest>(adapter_.forest());
}

std::shared_ptr<const Forest> LiveLearner::handOut() {
  changed_since_swap_ = false;
  last_swap_ = std::chrono::steady_clock::now();
  ++swaps_;
  return std::make_shared<const Forest>(adapter_.forest());
}

LiveLearner::Status LiveLearner::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  Status s;
  s.adapter = adapter_.stats();
  s.keyframes = keyframe_count_;
  s.swaps = swaps_;
  if (last_swap_) s.last_swap_age_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - *last_swap_).count();
  s.capped = options_.learn_max_keyframes > 0 && keyframe_count_ >= options_.learn_max_keyframes;
  return s;
}

}  // namespace ros
}  // namespace btrf
