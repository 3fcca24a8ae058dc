#include "live_learner.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <sstream>

#include "btrf/error.h"
#include "btrf/forest/trainer.h"
#include "btrf/geometry/pose.h"
#include "btrf/pipeline/rgbd_relocalizer.h"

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

int64_t imageBytes(const RgbdFrame& f) {
  return static_cast<int64_t>(f.color.total() * f.color.elemSize() + f.depth.total() * f.depth.elemSize());
}

// Thrown from the training's progress callback (between tree levels, outside any OpenMP region) to abandon it.
struct Abandoned {};

// Frames of `frames` relocalized within 5 cm / 5 deg of their stored pose by `forest`.
int validate(const std::shared_ptr<const Forest>& forest, const std::vector<RgbdFrame>& frames,
             const RgbdRelocalizerOptions& options) {
  if (!forest) return -1;
  const RgbdRelocalizer relocalizer(forest, options);
  int good = 0;
  for (const RgbdFrame& f : frames) {
    const RelocalizationResult r = relocalizer.relocalize(f);
    if (!r.success) continue;
    const PoseError e = poseError(r.world_from_camera.matrix(), f.world_from_camera);
    if (e.translation_m <= 0.05 && e.rotation_deg <= 5.0) ++good;
  }
  return good;
}

double secondsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

LiveLearner::LiveLearner(const Forest* structure, const NodeOptions& options,
                         const RgbdRelocalizerOptions& relocalizer, Installer installer)
    : options_(options), relocalizer_(relocalizer), installer_(std::move(installer)),
      keyframes_(keyframeOptions(options)) {
  if (structure) adapter_ = std::make_shared<LeafAdapter>(*structure, adaptationOptions(options));
  else adaptationOptions(options);  // validates the options all the same
  if (!options_.learn_retrain) {
    if (!adapter_) throw Error("live learning without a structure needs learn_retrain true");
    return;
  }
  if (!installer_) throw Error("LiveLearner: retraining needs an installer");
  relocalizer_.threads = options_.learn_retrain_threads;
  thread_ = std::thread([this] { retrainLoop(); });
}

LiveLearner::~LiveLearner() { stop(); }

void LiveLearner::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void LiveLearner::store(RgbdFrame frame) {
  if (!options_.learn_retrain || options_.learn_stored_keyframes <= 0) return;
  frame.has_pose = true;
  // frameFromMessages wraps bgr8 colour and 32FC1 depth in the message's buffer without a copy (no refcount,
  // cv::Mat::u null): kept beyond the message, they must own their pixels.
  if (!frame.color.empty() && !frame.color.u) frame.color = frame.color.clone();
  if (!frame.depth.empty() && !frame.depth.u) frame.depth = frame.depth.clone();
  Stored s{std::move(frame), keyframe_count_ - 1};  // called after the count went up: numbered from 0
  if (static_cast<int>(stored_.size()) < options_.learn_stored_keyframes) {
    stored_.push_back(std::move(s));
  } else {
    // Reservoir sampling over all keyframes so far: the kept ones stay a uniform sample of the whole run.
    std::uniform_int_distribution<int64_t> pick(0, keyframe_count_ - 1);
    const int64_t j = pick(rng_);
    if (j < static_cast<int64_t>(stored_.size())) stored_[static_cast<size_t>(j)] = std::move(s);
  }
  wake_.notify_all();
}

bool LiveLearner::retrainDue() const {
  if (retraining_ || stored_.empty()) return false;
  if (static_cast<int64_t>(stored_.size()) < options_.learn_retrain_min_keyframes) return false;
  return static_cast<double>(keyframe_count_) >= options_.learn_retrain_growth * static_cast<double>(trained_on_) &&
         keyframe_count_ > trained_on_;
}

std::shared_ptr<const Forest> LiveLearner::addFrame(const std::function<RgbdFrame()>& make_frame,
                                                    const Eigen::Matrix4d& model_from_camera, bool* keyframe) {
  std::lock_guard<std::mutex> lock(mutex_);
  *keyframe = false;
  const bool capped = options_.learn_max_keyframes > 0 && keyframe_count_ >= options_.learn_max_keyframes;
  if (!capped && keyframes_.accept(model_from_camera)) {
    RgbdFrame frame;
    try {
      frame = make_frame();
      frame.world_from_camera = model_from_camera;
      if (adapter_) adapter_->addFrame(frame, model_from_camera);
    } catch (...) {
      keyframes_.reset();  // the frame was not learnt: the next one is a keyframe
      throw;
    }
    if (adapter_) {
      adapter_->updateLeaves(options_.learn_leaves_per_frame);  // 0: every changed leaf
      changed_since_swap_ = true;
    }
    ++keyframe_count_;
    store(std::move(frame));
    *keyframe = true;
  }
  if (!changed_since_swap_) return nullptr;
  if (last_swap_ && secondsSince(*last_swap_) < options_.learn_swap_period) return nullptr;
  return handOut();
}

std::shared_ptr<const Forest> LiveLearner::flush() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!adapter_) return nullptr;
  if (adapter_->stats().leaves_dirty > 0) {
    adapter_->updateLeaves(0);
    changed_since_swap_ = true;
  }
  if (!changed_since_swap_) return nullptr;
  return handOut();
}

Forest LiveLearner::snapshot() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!adapter_) throw Error("nothing learnt yet: no structure, and no forest trained from the keyframes so far");
  if (adapter_->stats().leaves_dirty > 0) {
    adapter_->updateLeaves(0);
    changed_since_swap_ = true;
  }
  return adapter_->forest();
}

std::shared_ptr<const Forest> LiveLearner::reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (adapter_) adapter_->reset();
  keyframes_.reset();
  keyframe_count_ = 0;
  changed_since_swap_ = false;
  last_swap_.reset();  // the first keyframe after a reset is swapped in at once
  stored_.clear();
  trained_on_ = 0;
  ++generation_;  // retrained_in_use_ stays: the structure does
  in_use_ = adapter_ ? std::make_shared<const Forest>(adapter_->forest()) : nullptr;
  return in_use_;
}

std::shared_ptr<const Forest> LiveLearner::handOut() {
  changed_since_swap_ = false;
  last_swap_ = std::chrono::steady_clock::now();
  ++swaps_;
  in_use_ = std::make_shared<const Forest>(adapter_->forest());
  return in_use_;
}

std::shared_ptr<const Forest> LiveLearner::commit(const Retrained& retrained) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (retrained.generation != generation_ || !retrained.adapter) return nullptr;
  // The last keyframes since the refill (a few: the training thread caught up before), then the new structure.
  for (const Stored& k : stored_)
    if (k.index >= retrained.refilled_until) retrained.adapter->addFrame(k.frame, k.frame.world_from_camera);
  retrained.adapter->updateLeaves(0);
  adapter_ = retrained.adapter;
  retrained_in_use_ = true;
  ++adopted_;
  return handOut();
}

void LiveLearner::retrainLoop() {
  // A lower priority for this thread only (Linux: nice applies per thread): the relocalizer and the callbacks
  // come first on a busy machine.
  setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return stop_ || retrainDue(); });
    if (stop_) return;
    retraining_ = true;
    const uint64_t generation = generation_;
    const int64_t keyframes = keyframe_count_;
    std::vector<RgbdFrame> frames;
    frames.reserve(stored_.size());
    std::vector<std::pair<int64_t, size_t>> by_time;
    for (size_t i = 0; i < stored_.size(); ++i) {
      frames.push_back(stored_[i].frame);  // cv::Mat: shared pixels, no copy
      by_time.emplace_back(stored_[i].index, i);
    }
    std::shared_ptr<const Forest> current = in_use_;
    const bool current_retrained = retrained_in_use_;
    trained_on_ = keyframes;
    lock.unlock();

    const auto t0 = std::chrono::steady_clock::now();
    Retrained result;
    result.generation = generation;
    std::ostringstream message;
    bool adopt = false;
    try {
      // Held out: the newest kept keyframes (the views a relocalization soon after is likeliest to meet), unless
      // there is no forest to compare with yet.
      std::sort(by_time.rbegin(), by_time.rend());
      // Fewer than 3 to hold out: no comparison (too noisy), the structure in use stays.
      size_t held = current ? std::min<size_t>(static_cast<size_t>(options_.learn_retrain_validation),
                                               frames.size() / 3)
                            : 0;
      if (held < 3) held = 0;
      std::vector<RgbdFrame> training, check;
      for (size_t i = 0; i < by_time.size(); ++i)
        (i < held ? check : training).push_back(frames[by_time[i].second]);
      std::reverse(training.begin(), training.end());  // time order
      TrainingOptions t;
      t.threads = options_.learn_retrain_threads;
      t.seed = static_cast<uint64_t>(keyframes);
      const Forest trained = trainForest(training, t, [this](const TrainingProgress&) {
        std::lock_guard<std::mutex> l(mutex_);
        if (stop_) throw Abandoned();
      });
      const auto refill = [&](const Forest& structure) {
        auto adapter = std::make_shared<LeafAdapter>(structure, adaptationOptions(options_));
        for (const RgbdFrame& f : training) {
          adapter->addFrame(f, f.world_from_camera);
          std::lock_guard<std::mutex> l(mutex_);
          if (stop_) throw Abandoned();
        }
        adapter->updateLeaves(0);
        return adapter;
      };
      // Both structures refilled from the same frames, both relocalizing the held-out ones.
      result.adapter = refill(trained);
      int new_good = 0, old_good = 0;
      if (held > 0) {
        new_good = validate(std::make_shared<const Forest>(result.adapter->forest()), check, relocalizer_);
        old_good = validate(std::make_shared<const Forest>(refill(*current)->forest()), check, relocalizer_);
        // Better, or as good (and not nothing) against an earlier retrained structure, which saw fewer frames; a
        // given structure stays on a tie.
        adopt = new_good > old_good || (new_good == old_good && new_good > 0 && current_retrained);
      } else {
        adopt = !current;
      }
      message << "trained on " << training.size() << " of " << keyframes << " keyframes in " << secondsSince(t0)
              << " s; ";
      if (held > 0)
        message << "refilled from them, " << new_good << " of " << held
                << " held-out newest keyframes within 5 cm / 5 deg against " << old_good
                << " with the structure in use";
      else
        message << (current ? "too few keyframes to hold 3 out" : "no forest yet");
      message << (adopt ? ": adopted" : ": kept the structure in use");
      if (adopt) {
        // The held-out keyframes and those that arrived meanwhile too (in rounds outside the lock; commit() adds
        // the last few).
        for (const RgbdFrame& f : check) result.adapter->addFrame(f, f.world_from_camera);
        result.refilled_until = keyframes;
        for (int round = 0; round < 3; ++round) {
          std::vector<RgbdFrame> newer;
          {
            std::lock_guard<std::mutex> l(mutex_);
            if (stop_) throw Abandoned();
            for (const Stored& k : stored_)
              if (k.index >= result.refilled_until) newer.push_back(k.frame);
            result.refilled_until = keyframe_count_;
          }
          if (newer.empty()) break;
          for (const RgbdFrame& f : newer) result.adapter->addFrame(f, f.world_from_camera);
        }
      }
    } catch (const Abandoned&) {
      return;
    } catch (const std::exception& e) {
      message << "retraining on " << frames.size() << " keyframes failed: " << e.what();
    }
    result.message = message.str();
    const double took = secondsSince(t0);
    if (!adopt) result.adapter.reset();
    installer_(*this, result);  // calls commit(), which installs nothing when not adopted

    lock.lock();
    retraining_ = false;
    if (generation == generation_) {
      ++retrains_;
      last_retrain_s_ = took;
      last_retrain_end_ = std::chrono::steady_clock::now();
      last_retrain_ = result.message;
    }
  }
}

LiveLearner::Status LiveLearner::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  Status s;
  if (adapter_) s.adapter = adapter_->stats();
  s.has_structure = adapter_ != nullptr || retrained_in_use_;
  s.keyframes = keyframe_count_;
  s.stored_keyframes = static_cast<int64_t>(stored_.size());
  for (const Stored& k : stored_) s.stored_bytes += imageBytes(k.frame);
  s.swaps = swaps_;
  if (last_swap_) s.last_swap_age_s = secondsSince(*last_swap_);
  s.capped = options_.learn_max_keyframes > 0 && keyframe_count_ >= options_.learn_max_keyframes;
  s.retrains = retrains_;
  s.retrains_adopted = adopted_;
  s.retraining = retraining_;
  s.retrained_in_use = retrained_in_use_;
  s.last_retrain_s = last_retrain_s_;
  if (last_retrain_end_) s.last_retrain_age_s = secondsSince(*last_retrain_end_);
  s.last_retrain = last_retrain_;
  return s;
}

}  // namespace ros
}  // namespace btrf
