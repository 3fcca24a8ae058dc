#include "btrf/learning/live_learner.h"

#include <pthread.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "btrf/error.h"
#include "btrf/geometry/pose.h"
#include "btrf/forest/trainer.h"
#include "btrf/map/map_refinement.h"
#include "btrf/pipeline/rgbd_relocalizer.h"

namespace btrf {
namespace {

// A keyframe gives at least this many training pixels to a capped retraining (learn_retrain_samples).
constexpr int kMinRetrainPixels = 50;

int64_t imageBytes(const RgbdFrame& f) {
  return static_cast<int64_t>(f.color.total() * f.color.elemSize() + f.depth.total() * f.depth.elemSize());
}

double secondsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// Thrown from a stage's progress (between tree levels, outside any OpenMP region) to abandon a training.
struct Abandoned {};

// The held-out frames relocalized by forest (its forest alone, as the offline calibration's folds): the number within
// 5 cm / 5 deg, and each pose in *poses.
int validate(const std::shared_ptr<const Forest>& forest, const std::vector<RgbdFrame>& frames,
             const RgbdRelocalizerOptions& options, std::vector<HeldOutPose>* poses) {
  Model model;
  model.forest = forest;
  PipelineOptions p;
  p.rgbd = options;
  const std::shared_ptr<const Relocalizer> relocalizer = openRelocalizer(model, p);
  int good = 0;
  for (const RgbdFrame& f : frames) {
    const RelocalizationResult r = relocalizer->relocalize(f);
    if (!r.success) continue;
    const HeldOutPose h = heldOutPose(f, r);
    poses->push_back(h);
    good += h.correct;
  }
  return good;
}

MapCloudOptions mapOptions(const LiveLearningOptions& o) {
  MapCloudOptions m;
  if (o.map_voxel_m > 0.0) m.voxel_m = o.map_voxel_m;
  return m;
}

void requireNonNegative(double v, const char* name) {
  if (!(v >= 0.0) || !std::isfinite(v)) throw Error(std::string(name) + " must be >= 0");
}

}  // namespace

void LiveLearningOptions::validate() const {
  requireNonNegative(keyframes.distance_m, "learn_keyframe_distance");
  requireNonNegative(keyframes.angle_deg, "learn_keyframe_angle");
  if (adaptation.reservoir_size < 1) throw Error("learn_reservoir_size must be >= 1");
  if (adaptation.pixels_per_frame < 1) throw Error("learn_pixels_per_frame must be >= 1");
  adaptation.validate();
  if (leaves_per_frame < 0) throw Error("learn_leaves_per_frame must be >= 0");
  requireNonNegative(swap_period_s, "learn_swap_period");
  if (max_keyframes < 0) throw Error("learn_max_keyframes must be >= 0");
  if (!(retrain_growth > 1.0)) throw Error("learn_retrain_growth must be > 1");
  if (retrain_min_keyframes < 1) throw Error("learn_retrain_min_keyframes must be >= 1");
  if (stored_keyframes < 0) throw Error("learn_stored_keyframes must be >= 0");
  if (retrain_threads < 1) throw Error("learn_retrain_threads must be >= 1");
  if (retrain_validation < 0) throw Error("learn_retrain_validation must be >= 0");
  if (retrain_pixels < 1) throw Error("learn_retrain_pixels must be >= 1");
  if (retrain_samples < 0) throw Error("learn_retrain_samples must be >= 0");
  requireNonNegative(map_voxel_m, "learn_map_voxel");
  if (map_voxel_m != 0.0) {
    MapCloudOptions m;
    m.voxel_m = map_voxel_m;
    m.validate();
  }
  if (!(map_growth > 1.0)) throw Error("learn_map_growth must be > 1");
  if (calibration_samples < 0) throw Error("learn_calibration_samples must be >= 0");
  if (calibration_gap < 0) throw Error("learn_calibration_gap must be >= 0");
}

LiveLearner::LiveLearner(const Forest* structure, const LiveLearningOptions& options,
                         const RgbdRelocalizerOptions& relocalizer, Installer installer)
    : options_(options), relocalizer_(relocalizer), installer_(std::move(installer)),
      keyframes_(options.keyframes), map_builder_(mapOptions(options)) {
  options_.validate();
  fallback_ = structure ? structure->poseCalibration() : PoseCalibration::defaultFit();
  if (structure) {
    Forest bare = *structure;
    bare.setKeypointMap(nullptr);  // another scene's (the structure's training frames), not the live one's
    adapter_ = std::make_shared<LeafAdapter>(bare, options_.adaptation);
  }
  if (!options_.retrain && !adapter_) throw Error("live learning without a structure needs learn_retrain true");
  if (options_.retrain && !installer_) throw Error("LiveLearner: retraining needs an installer");
  relocalizer_.threads = options_.retrain_threads;
  if (options_.retrain) thread_ = std::thread([this] { retrainLoop(); });
  // The map needs an installer to hand its maps to (without one, refilling only: no map).
  if (options_.map_voxel_m > 0.0 && installer_) map_thread_ = std::thread([this] { mapLoop(); });
}

LiveLearner::~LiveLearner() { stop(); }

void LiveLearner::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (map_thread_.joinable()) map_thread_.join();
}

void LiveLearner::store(RgbdFrame frame) {
  if (!options_.retrain || options_.stored_keyframes <= 0) return;
  frame.has_pose = true;
  // A frame converted from a ROS message may wrap the message's buffer without a copy (no refcount, cv::Mat::u
  // null): kept beyond the message, it must own its pixels.
  if (!frame.color.empty() && !frame.color.u) frame.color = frame.color.clone();
  if (!frame.depth.empty() && !frame.depth.u) frame.depth = frame.depth.clone();
  Stored s{std::move(frame), keyframe_count_ - 1};  // called after the count went up: numbered from 0
  if (static_cast<int>(stored_.size()) < options_.stored_keyframes) {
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
  if (static_cast<int64_t>(stored_.size()) < options_.retrain_min_keyframes) return false;
  return static_cast<double>(keyframe_count_) >= options_.retrain_growth * static_cast<double>(trained_on_) &&
         keyframe_count_ > trained_on_;
}

std::shared_ptr<const Model> LiveLearner::addFrame(const std::function<RgbdFrame()>& make_frame,
                                                   const Eigen::Matrix4d& model_from_camera, bool* keyframe) {
  std::lock_guard<std::mutex> lock(mutex_);
  *keyframe = false;
  const bool capped = options_.max_keyframes > 0 && keyframe_count_ >= options_.max_keyframes;
  if (!capped && keyframes_.accept(model_from_camera)) {
    RgbdFrame frame;
    try {
      frame = make_frame();
      frame.world_from_camera = model_from_camera;
      frame.has_pose = true;
      if (adapter_) adapter_->addFrame(frame, model_from_camera);
    } catch (...) {
      keyframes_.reset();  // the frame was not learnt: the next one is a keyframe
      throw;
    }
    if (adapter_) {
      adapter_->updateLeaves(options_.leaves_per_frame);  // 0: every changed leaf
      changed_since_swap_ = true;
    }
    ++keyframe_count_;
    if (map_thread_.joinable()) {
      map_builder_.add(frame, model_from_camera);
      ++map_keyframes_;
      if (options_.keypoint_map && keypoint_keyframes_.accept(model_from_camera)) {
        RgbdFrame k = frame;  // the keypoint map's keyframes (5 cm or 5 deg apart), for the map thread's SIFT
        k.has_pose = true;    // buildKeypointMap skips frames without (a frame from messages has none of its own)
        if (!k.color.empty() && !k.color.u) k.color = k.color.clone();
        if (!k.depth.empty() && !k.depth.u) k.depth = k.depth.clone();
        keypoint_pending_.push_back(std::move(k));
      }
      wake_.notify_all();
    }
    store(std::move(frame));
    *keyframe = true;
  }
  if (!changed_since_swap_) return nullptr;
  if (last_swap_ && secondsSince(*last_swap_) < options_.swap_period_s) return nullptr;
  return handOut();
}

std::shared_ptr<const Model> LiveLearner::flush() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (map_keyframes_ > mapped_keyframes_ && !map_wanted_) {
    map_wanted_ = true;  // relocalizing from now on: the map of every keyframe so far
    wake_.notify_all();
  }
  if (!adapter_) return nullptr;
  if (adapter_->stats().leaves_dirty > 0) {
    adapter_->updateLeaves(0);
    changed_since_swap_ = true;
  }
  if (!changed_since_swap_) return nullptr;
  return handOut();
}

Model LiveLearner::current() const {
  Model m;
  Forest forest = adapter_->forest();
  if (calibration_) forest.setPoseCalibration(*calibration_);
  forest.setKeypointMap(keypoints_);
  m.forest = std::make_shared<const Forest>(std::move(forest));
  m.matcher = matcher_;
  m.map = map_;
  m.normals = normals_;
  m.refiner = refiner_;
  return m;
}

Model LiveLearner::snapshot() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!adapter_) throw Error("nothing learnt yet: no structure, and no forest trained from the keyframes so far");
  if (adapter_->stats().leaves_dirty > 0) {
    adapter_->updateLeaves(0);
    changed_since_swap_ = true;
  }
  return current();
}

std::shared_ptr<const Model> LiveLearner::reset() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (adapter_) adapter_->reset();
  keyframes_.reset();
  keyframe_count_ = 0;
  changed_since_swap_ = false;
  last_swap_.reset();  // the first keyframe after a reset is swapped in at once
  stored_.clear();
  trained_on_ = 0;
  keypoints_.reset();  // the forgotten keyframes' keypoints and map
  matcher_.reset();
  map_.reset();
  normals_.reset();
  refiner_.reset();
  map_builder_ = MapCloudBuilder(mapOptions(options_));
  map_keyframes_ = mapped_keyframes_ = 0;
  map_wanted_ = false;
  keypoint_keyframes_.reset();
  keypoint_pending_.clear();
  keypoint_growing_ = KeypointMap();
  pool_.clear();
  calibration_.reset();
  ++generation_;  // retrained_in_use_ stays: the structure does
  if (!adapter_) {
    in_use_.reset();
    return nullptr;
  }
  auto model = std::make_shared<const Model>(current());
  in_use_ = model->forest;
  return model;
}

std::shared_ptr<const Model> LiveLearner::handOut() {
  changed_since_swap_ = false;
  last_swap_ = std::chrono::steady_clock::now();
  ++swaps_;
  auto model = std::make_shared<const Model>(current());
  in_use_ = model->forest;
  return model;
}

std::shared_ptr<const Model> LiveLearner::commit(const Retrained& retrained) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (retrained.generation != generation_) return nullptr;
  if (retrained.calibration) calibration_ = retrained.calibration;
  if (retrained.has_keypoints) {
    keypoints_ = retrained.keypoints;
    matcher_ = retrained.matcher;
  }
  if (retrained.has_map) {
    map_ = retrained.map;
    normals_ = retrained.normals;
    refiner_ = retrained.refiner;
  }
  if (retrained.adapter) {
    // The last keyframes since the refill (a few: the training thread caught up before), then the new structure.
    for (const Stored& k : stored_)
      if (k.index >= retrained.refilled_until) retrained.adapter->addFrame(k.frame, k.frame.world_from_camera);
    retrained.adapter->updateLeaves(0);
    adapter_ = retrained.adapter;
    retrained_in_use_ = true;
    ++adopted_;
  }
  if (!adapter_ || (!retrained.adapter && !retrained.calibration && !retrained.has_keypoints && !retrained.has_map))
    return nullptr;
  return handOut();
}

void LiveLearner::retrainLoop() {
  // A lower priority for this thread only (Linux: nice applies per thread): the relocalizer and the callbacks
  // come first on a busy machine.
  setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
  pthread_setname_np(pthread_self(), "btrf_retrain");  // top -H, /proc/PID/task/*/comm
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
    std::vector<HeldOutPose> pool = pool_;
    trained_on_ = keyframes;
    lock.unlock();

    const auto t0 = std::chrono::steady_clock::now();
    const auto stopped = [this] {
      std::lock_guard<std::mutex> l(mutex_);
      return stop_;
    };
    Retrained result;
    result.generation = generation;
    std::ostringstream message;
    bool adopt = false;
    try {
      // Held out: the newest kept keyframes (the views a relocalization soon after is likeliest to meet), unless
      // there is no forest to compare with yet.
      std::sort(by_time.rbegin(), by_time.rend());
      // Fewer than 3 to hold out: no comparison (too noisy), the structure in use stays.
      size_t held =
          current ? std::min<size_t>(static_cast<size_t>(options_.retrain_validation), frames.size() / 3) : 0;
      if (held < 3) held = 0;
      std::vector<RgbdFrame> training, check;
      // Between them and the training keyframes, a gap (left out of the comparison's refill, put back after): the
      // held-out views then lie some way off the training path, as a relocalization's do, and not one frame from a
      // training frame (newest keyframes held out next to the training ones fitted a covariance too confident).
      const size_t gap = held > 0 ? std::min<size_t>(static_cast<size_t>(options_.calibration_gap),
                                                     frames.size() > 2 * held ? (frames.size() - 2 * held) / 2 : 0)
                                  : 0;
      std::vector<RgbdFrame> gap_frames;
      for (size_t i = 0; i < by_time.size(); ++i)
        (i < held ? check : i < held + gap ? gap_frames : training).push_back(frames[by_time[i].second]);
      std::reverse(training.begin(), training.end());  // time order
      // The forest of btrf_train's recipe (the calibration is fitted below on the held-out keyframes, the map and
      // the keypoint map are the map thread's).
      TrainingOptions training_options;
      training_options.threads = options_.retrain_threads;
      training_options.seed = static_cast<uint64_t>(keyframes);
      training_options.pixels_per_frame = options_.retrain_pixels;
      if (options_.retrain_samples > 0 && !training.empty())
        training_options.pixels_per_frame = std::max<int>(
            kMinRetrainPixels, std::min<int64_t>(options_.retrain_pixels,
                                                 options_.retrain_samples / static_cast<int64_t>(training.size())));
      const Forest trained = trainForest(training, training_options, [&](const TrainingProgress&) {
        if (stopped()) throw Abandoned();
      });
      const auto refill = [&](const Forest& structure) {
        auto adapter = std::make_shared<LeafAdapter>(structure, options_.adaptation);
        for (const RgbdFrame& f : training) {
          adapter->addFrame(f, f.world_from_camera);
          if (stopped()) throw Abandoned();
        }
        adapter->updateLeaves(0);
        return adapter;
      };
      // Both structures refilled from the same frames, both relocalizing the held-out ones.
      result.adapter = refill(trained);
      int new_good = 0, old_good = 0;
      std::vector<HeldOutPose> new_poses, old_poses;
      if (held > 0) {
        new_good = validate(std::make_shared<const Forest>(result.adapter->forest()), check, relocalizer_, &new_poses);
        old_good = validate(std::make_shared<const Forest>(refill(*current)->forest()), check, relocalizer_,
                            &old_poses);
        // Better, or as good (and not nothing) against an earlier retrained structure, which saw fewer frames; a
        // given structure stays on a tie.
        adopt = new_good > old_good || (new_good == old_good && new_good > 0 && current_retrained);
      } else {
        adopt = !current;
      }
      message << "trained on " << training.size() << " of " << keyframes << " keyframes ("
              << training_options.pixels_per_frame << " pixels each) in " << secondsSince(t0) << " s; ";
      if (held > 0)
        message << "refilled from them, " << new_good << " of " << held << " held-out newest keyframes (" << gap
                << " keyframes before them left out) within 5 cm / 5 deg against " << old_good
                << " with the structure in use";
      else
        message << (current ? "too few keyframes to hold 3 out" : "no forest yet");
      message << (adopt ? ": adopted" : ": kept the structure in use");
      // The calibration: the held-out poses of the structure kept, pooled with the earlier ones.
      for (const HeldOutPose& h : adopt ? new_poses : old_poses) pool.push_back(h);
      if (pool.size() > static_cast<size_t>(options_.calibration_samples))
        pool.erase(pool.begin(), pool.end() - options_.calibration_samples);
      if (pool.size() >= 5) {
        try {
          const CalibrationReport k = calibrationFromHeldOut(pool);
          // Never more confident than the calibration the model had before one was fitted: the held-out keyframes
          // lie next to the training path, nearer than the views a relocalization meets, and alone they fitted a
          // covariance that held 21-34 % of the lost frames' poses (docs/learning.md).
          PoseCalibration c = k.calibration;
          if (fallback_.effective_inliers > 0.0)
            c.effective_inliers = c.effective_inliers > 0.0 ? std::min(c.effective_inliers, fallback_.effective_inliers)
                                                            : fallback_.effective_inliers;
          c.floor_translation_m = std::max(c.floor_translation_m, fallback_.floor_translation_m);
          c.floor_rotation_deg = std::max(c.floor_rotation_deg, fallback_.floor_rotation_deg);
          result.calibration = c;
          message << "; calibration fitted on " << k.poses << " held-out poses (" << k.calibration.fitted_inside_95_pct
                  << " % inside the 95 % ellipsoid)";
        } catch (const Error& e) {
          message << "; calibration not fitted: " << e.what();
        }
      }
      if (adopt) {
        // The held-out keyframes and those that arrived meanwhile too (in rounds outside the lock; commit() adds
        // the last few).
        for (auto it = gap_frames.rbegin(); it != gap_frames.rend(); ++it)
          result.adapter->addFrame(*it, it->world_from_camera);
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
      adopt = false;
    }
    result.message = message.str();
    const double took = secondsSince(t0);
    if (!adopt) result.adapter.reset();
    installer_(*this, result);  // calls commit()

    lock.lock();
    retraining_ = false;
    if (generation == generation_) {
      ++retrains_;
      last_retrain_s_ = took;
      last_retrain_end_ = std::chrono::steady_clock::now();
      last_retrain_ = result.message;
      pool_ = std::move(pool);
    }
  }
}

bool LiveLearner::mapDue() const {
  if (mapping_ || map_keyframes_ <= mapped_keyframes_) return false;
  return map_wanted_ || mapped_keyframes_ == 0 ||
         static_cast<double>(map_keyframes_) >= options_.map_growth * static_cast<double>(mapped_keyframes_);
}

void LiveLearner::mapLoop() {
  setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);  // as the training thread
  pthread_setname_np(pthread_self(), "btrf_map");
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return stop_ || mapDue(); });
    if (stop_) return;
    mapping_ = true;
    map_wanted_ = false;
    const uint64_t generation = generation_;
    const int64_t keyframes = map_keyframes_;
    const MapCloudBuilder builder = map_builder_;  // a copy: the keyframes go on being added meanwhile
    std::vector<RgbdFrame> keypoint_frames = std::move(keypoint_pending_);
    keypoint_pending_.clear();
    lock.unlock();
    Retrained result;
    result.generation = generation;
    try {
      // The keypoints of the keyframes that came since the last map (SIFT: the costly part, once per keyframe),
      // added to the keypoint map of the earlier ones.
      if (!keypoint_frames.empty()) {
        KeypointMapOptions k;
        k.keyframes = KeyframeOptions{0.0, 0.0};  // chosen already (keypoint_keyframes_)
        const KeypointMap part = buildKeypointMap(keypoint_frames, k);
        std::lock_guard<std::mutex> l(mutex_);
        if (generation == generation_) {
          keypoint_growing_.positions.insert(keypoint_growing_.positions.end(), part.positions.begin(),
                                             part.positions.end());
          keypoint_growing_.descriptors.insert(keypoint_growing_.descriptors.end(), part.descriptors.begin(),
                                               part.descriptors.end());
          result.keypoints = std::make_shared<const KeypointMap>(keypoint_growing_);
        }
      }
      if (result.keypoints && result.keypoints->size() >= 2) {
        result.matcher = std::make_shared<const KeypointMatcher>(result.keypoints);
        result.has_keypoints = true;
      }
      auto cloud = std::make_shared<const MapCloud>(builder.cloud());
      std::shared_ptr<const MapNormals> normals;
      std::string why;
      result.refiner = cloud->empty() ? nullptr : makeMapRefiner(*cloud, &normals, &why);
      result.map = std::move(cloud);
      result.normals = std::move(normals);
      result.has_map = true;
      installer_(*this, result);
    } catch (const std::exception&) {
      // A map that cannot be built (no valid depth so far): the next keyframes try again.
    }
    lock.lock();
    mapping_ = false;
    if (generation == generation_) {
      mapped_keyframes_ = keyframes;
      ++map_builds_;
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
  s.capped = options_.max_keyframes > 0 && keyframe_count_ >= options_.max_keyframes;
  s.retrains = retrains_;
  s.retrains_adopted = adopted_;
  s.retraining = retraining_;
  s.retrained_in_use = retrained_in_use_;
  s.last_retrain_s = last_retrain_s_;
  if (last_retrain_end_) s.last_retrain_age_s = secondsSince(*last_retrain_end_);
  s.last_retrain = last_retrain_;
  s.calibration_samples = static_cast<int>(pool_.size());
  s.calibrated = calibration_.has_value();
  if (keypoints_) s.keypoints = keypoints_->size();
  if (map_) s.map_points = map_->size();
  s.mapped_keyframes = mapped_keyframes_;
  s.map_builds = map_builds_;
  return s;
}

}  // namespace btrf
