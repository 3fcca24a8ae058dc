#pragma once
// Live learning beside a SLAM (the nodelet's ~learn; docs/learning.md, "Learning live"), ROS-free:
// - leaf refilling: a LeafAdapter over a structure's split nodes, fed with keyframes chosen by motion
//   (KeyframeSelector) from the frames whose SLAM pose is known; usable from the first keyframe;
// - background retraining: the keyframes are also kept (at most stored_keyframes, random replacement beyond), and
//   a thread of its own trains a new structure on them (learning/model_builder.h's forest stage) whenever their
//   number has grown by retrain_growth since the last training, holding out the newest retrain_validation
//   keyframes. The new structure and the one in use are both refilled from the same kept keyframes and relocalize
//   the held-out ones; when the new one does at least as well it is adopted: its adapter (refilled from every kept
//   keyframe, the held-out ones and those that arrived meanwhile too) replaces the one in use. Without a structure
//   the first forest is trained from the first retrain_min_keyframes keyframes and adopted as it is.
// - a complete model: every retraining also fits the pose calibration on the held-out relocalizations of the
//   structure it keeps (pooled over the last calibration_samples of them: each retraining holds out few);
//   a second thread keeps the map cloud of every keyframe (MapCloudBuilder, fed as they come) and the keypoint map
//   (SIFT once per keyframe 5 cm or 5 deg from the last, as buildKeypointMap chooses them), and rebuilds the map,
//   its refiner and the keypoints' kd-tree each time the keyframes grew by map_growth (and when learning stops),
//   so that both keep up with the leaves. The
//   model handed out has what a model trained offline has (but a SIFT forest): the verifier, the refinement and
//   ~map_cloud work on it, and a saved one opens as any model file.
// Thread-safe (one lock for the state; training, validation and building run outside it).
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

#include "btrf/forest/leaf_adaptation.h"
#include "btrf/learning/live_learning_options.h"
#include "btrf/map/map_cloud.h"
#include "btrf/pipeline/calibration.h"
#include "btrf/pipeline/model.h"
#include "btrf/pipeline/rgbd_options.h"
#include "btrf/rgb/keypoint_matching.h"

namespace btrf {

class LiveLearner {
 public:
  struct Status {
    LeafAdaptationStats adapter;    // all zero without a structure
    bool has_structure = false;     // a structure to refill (given, or retrained)
    int64_t keyframes = 0;          // keyframes added since the start or the last reset
    int64_t stored_keyframes = 0;   // kept for retraining
    int64_t stored_bytes = 0;       // their images
    int64_t swaps = 0;              // models handed out (refilled and retrained)
    double last_swap_age_s = -1.0;  // -1: none yet
    bool capped = false;            // max_keyframes reached
    int64_t retrains = 0;           // trainings finished
    int64_t retrains_adopted = 0;   // of which handed over
    bool retraining = false;        // a training is running
    bool retrained_in_use = false;  // the structure in use is a retrained one
    double last_retrain_s = -1.0;   // how long the last training (and its validation and building) took; -1: none
    double last_retrain_age_s = -1.0;
    std::string last_retrain;       // what the last training gave (keyframes, validation, adopted or not)
    int calibration_samples = 0;    // held-out poses in the calibration pool
    bool calibrated = false;        // the model's calibration is fitted (else the structure's, or the default fit)
    size_t keypoints = 0;           // in the model's keypoint map
    size_t map_points = 0;          // in its map cloud
    int64_t mapped_keyframes = 0;   // keyframes in that map
    int64_t map_builds = 0;         // maps built
  };

  // What the background threads made, for the installer (called from their threads with this learner), which must
  // call commit() with it, under whatever lock keeps it from racing the model slot's other writers, and install the
  // model commit() returns (null: a reset happened meanwhile, or nothing to hand out). The training thread calls it
  // after every training, adopted or not (message says which): a structure kept still gets the new calibration and
  // keypoint map. The map thread calls it (message empty) with each map it builds.
  struct Retrained {
    uint64_t generation = 0;
    std::string message;                   // empty: a map update
    std::shared_ptr<LeafAdapter> adapter;  // adopted: over the new structure, refilled from the kept keyframes
    int64_t refilled_until = 0;            // keyframes numbered below this are in adapter
    std::optional<PoseCalibration> calibration;  // fitted on the pooled held-out poses
    bool has_keypoints = false;            // keypoints and matcher below are new (null: none built)
    std::shared_ptr<const KeypointMap> keypoints;
    std::shared_ptr<const KeypointMatcher> matcher;
    bool has_map = false;                  // map, normals and refiner below are new
    std::shared_ptr<const MapCloud> map;
    std::shared_ptr<const MapNormals> normals;
    std::shared_ptr<const MapRefiner> refiner;
  };
  using Installer = std::function<void(LiveLearner&, const Retrained&)>;

  // structure: an RGB-D forest whose leaves are dropped (its calibration is kept until one is fitted; its keypoint
  // map and map are another scene's and are not used); null: none (the first forest comes from retraining).
  // relocalizer: the options of the validation relocalizations (threads: retrain_threads). installer may be empty
  // when retrain is false. Throws btrf::Error for bad options, or without a structure and retraining off.
  LiveLearner(const Forest* structure, const LiveLearningOptions& options, const RgbdRelocalizerOptions& relocalizer,
              Installer installer);
  ~LiveLearner();  // stop()
  // Stops the training thread (a running training is abandoned at its next tree level or stage; an installer call
  // under way finishes first) and waits for it. No training starts after it. Idempotent.
  void stop();
  LiveLearner(const LiveLearner&) = delete;
  LiveLearner& operator=(const LiveLearner&) = delete;

  // A frame with its model_from_camera pose: added when it is a keyframe (and the cap is not reached), then up
  // to leaves_per_frame changed leaves are recomputed. Returns the refilled model when it is due for the model slot
  // (swap_period_s), null otherwise. Throws btrf::Error for a bad frame or pose. The frame is made (make_frame) only
  // for a keyframe.
  std::shared_ptr<const Model> addFrame(const std::function<RgbdFrame()>& make_frame,
                                        const Eigen::Matrix4d& model_from_camera, bool* keyframe);
  // Every changed leaf recomputed; the refilled model when something changed since the last one handed out, else
  // null.
  std::shared_ptr<const Model> flush();
  // The model as it is now (for ~save_model: saveModel writes it); throws btrf::Error when there is none yet.
  Model snapshot();
  // Leaves emptied, keyframes forgotten (a running training is discarded), the keypoint map, map and calibration
  // pool dropped; the structure stays (the given one, or the last retrained one). Returns the model for the slot:
  // the empty refillable one, or null while there is no structure.
  std::shared_ptr<const Model> reset();
  // See Retrained.
  std::shared_ptr<const Model> commit(const Retrained& retrained);
  Status status() const;

 private:
  std::shared_ptr<const Model> handOut();  // under mutex_
  Model current() const;                   // under mutex_: the adapter's forest with the parts
  void store(RgbdFrame frame);             // under mutex_
  void retrainLoop();
  bool retrainDue() const;                 // under mutex_
  void mapLoop();
  bool mapDue() const;                     // under mutex_

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  const LiveLearningOptions options_;
  RgbdRelocalizerOptions relocalizer_;
  Installer installer_;
  std::shared_ptr<LeafAdapter> adapter_;  // null without a structure (shared: a Retrained hands one over)
  KeyframeSelector keyframes_;
  int64_t keyframe_count_ = 0, swaps_ = 0;
  bool changed_since_swap_ = false;
  std::optional<std::chrono::steady_clock::time_point> last_swap_;
  // What the model has beside the refilled forest.
  std::optional<PoseCalibration> calibration_;  // fitted; empty: the structure's
  PoseCalibration fallback_;                    // the structure's, or the default fit: no fit is more confident
  std::shared_ptr<const KeypointMap> keypoints_;
  std::shared_ptr<const KeypointMatcher> matcher_;
  std::shared_ptr<const MapCloud> map_;
  std::shared_ptr<const MapNormals> normals_;
  std::shared_ptr<const MapRefiner> refiner_;
  std::vector<HeldOutPose> pool_;               // the calibration's held-out poses, oldest first
  // The map: every keyframe, voxel-filtered as it comes; rebuilt into map_ by the map thread.
  MapCloudBuilder map_builder_;
  int64_t map_keyframes_ = 0, mapped_keyframes_ = 0, map_builds_ = 0;
  bool map_wanted_ = false, mapping_ = false;
  // The keypoint map grows in the map thread too: the keyframes 5 cm or 5 deg apart wait in keypoint_pending_.
  KeyframeSelector keypoint_keyframes_{KeypointMapOptions{}.keyframes};
  std::vector<RgbdFrame> keypoint_pending_;
  KeypointMap keypoint_growing_;
  std::thread map_thread_;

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
  std::shared_ptr<const Forest> in_use_;  // the forest of the last model handed out or committed
  int64_t retrains_ = 0, adopted_ = 0;
  double last_retrain_s_ = -1.0;
  std::optional<std::chrono::steady_clock::time_point> last_retrain_end_;
  std::string last_retrain_;
  std::thread thread_;
};

}  // namespace btrf
