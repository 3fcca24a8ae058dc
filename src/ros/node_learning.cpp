#include "node_learning.h"

#include <sstream>

#include <ros/console.h>

#include "btrf/error.h"
#include "btrf/pipeline/model.h"
#include "btrf/pipeline/model_loader.h"
#include "btrf/ros/conversions.h"

namespace btrf {
namespace ros {

NodeLearning::NodeLearning(const NodeOptions& options, ModelSlot& slot, PosePublisher& publisher,
                           std::mutex& process_mutex, std::function<void()> installed)
    : options_(options), slot_(slot), publisher_(publisher), process_mutex_(process_mutex),
      installed_(std::move(installed)) {
  structure_ = options_.learn_structure.empty() ? options_.model : options_.learn_structure;
  if (structure_.empty() && !options_.learning.retrain) {
    ROS_FATAL("~learn is true, ~learn_retrain false and neither ~learn_structure nor ~model names a structure");
    throw Error("~learn_structure: empty (and ~model too): live learning without retraining needs a structure");
  }
  ROS_INFO("learning options: %s", describeLearningOptions(options_.learning).c_str());
  if (!options_.learn_structure.empty() && !options_.model.empty())
    ROS_WARN("~learn: ~model %s is not used (the relocalizer uses what it learns on %s)", options_.model.c_str(),
             structure_.c_str());
  size_t trees = 0;
  try {
    std::shared_ptr<const Forest> structure;
    if (!structure_.empty()) {
      structure = loadModel(structure_).forest;
      trees = structure->numTrees();
    }
    // Called from the learner's training thread: not between a frame's learning and its swap.
    auto installer = [this](LiveLearner& learner, const LiveLearner::Retrained& r) {
      {
        std::lock_guard<std::mutex> processing(process_mutex_);
        if (std::shared_ptr<const Model> model = learner.commit(r)) install(std::move(model));  // null: a reset
      }
      if (!r.message.empty()) ROS_INFO("learning: %s", r.message.c_str());
      publishLearntMap();
    };
    learner_ = std::make_unique<LiveLearner>(structure.get(), options_.learning, slot_.options().rgbd, installer);
  } catch (const std::exception& e) {
    ROS_FATAL("~learn_structure: cannot use %s: %s", structure_.c_str(), e.what());
    throw;
  }
  const LiveLearner::Status s = learner_->status();
  install(learner_->reset());
  const LiveLearningOptions& l = options_.learning;
  if (structure_.empty()) {
    ROS_INFO(
        "learning live without a structure: the first forest is trained from the first %d keyframes, retrained as "
        "they grow by %.2fx (at most %d kept; their images take about 2.1 MB each at 640 x 480), each time with "
        "%s, %s and the pose calibration of the held-out keyframes",
        l.retrain_min_keyframes, l.retrain_growth, l.stored_keyframes,
        l.keypoint_map ? "their keypoint map" : "no keypoint map", l.map_voxel_m > 0.0 ? "their map" : "no map");
    return;
  }
  ROS_INFO(
      "learning live on the structure %s: %zu trees, %ld leaves; reservoirs at most %.1f MB (%d samples a leaf, %ld "
      "B a sample)%s",
      structure_.c_str(), trees, static_cast<long>(s.adapter.leaves_total),
      1e-6 * static_cast<double>(s.adapter.leaves_total) * l.adaptation.reservoir_size *
          static_cast<double>(LeafAdapter::kBytesPerSample),
      l.adaptation.reservoir_size, static_cast<long>(LeafAdapter::kBytesPerSample),
      l.retrain ? "; retrained in the background from the kept keyframes" : "");
}

NodeLearning::~NodeLearning() { stop(); }

void NodeLearning::stop() {
  if (!learner_ || stopped_.exchange(true)) return;
  learner_->stop();
  const LiveLearner::Status s = learner_->status();
  ROS_INFO("learning: stopped after %ld keyframes (%ld kept), %ld trainings (%ld adopted), %ld maps (the last of %ld "
           "keyframes, %zu points), %zu keypoints, calibration %s",
           static_cast<long>(s.keyframes), static_cast<long>(s.stored_keyframes), static_cast<long>(s.retrains),
           static_cast<long>(s.retrains_adopted), static_cast<long>(s.map_builds),
           static_cast<long>(s.mapped_keyframes), s.map_points, s.keypoints,
           s.calibrated ? ("fitted on " + std::to_string(s.calibration_samples) + " held-out poses").c_str()
                        : "not fitted");
}

void NodeLearning::install(std::shared_ptr<const Model> model) {
  const LiveLearner::Status s = learner_->status();
  const std::string what = structure_.empty() ? std::string("the keyframes") : structure_;
  std::ostringstream status;
  if (!model) {
    status << "no forest yet: learning from the first " << options_.learning.retrain_min_keyframes
           << " keyframes (SLAM pose in tf), " << s.keyframes << " so far";
  } else if (s.retrained_in_use) {
    status << "learnt live: a structure retrained on the kept keyframes, refilled from " << s.adapter.frames << " of "
           << s.keyframes << " keyframes, " << s.adapter.leaves_filled << " of " << s.adapter.leaves_total
           << " leaves filled";
  } else {
    status << "learnt live on " << what << ": " << s.keyframes << " keyframes, " << s.adapter.leaves_filled << " of "
           << s.adapter.leaves_total << " leaves filled";
  }
  if (model) status << "; " << model->describe();
  slot_.install(std::move(model), "(learnt live on " + what + ")", status.str());
  if (installed_) installed_();
}

void NodeLearning::publishLearntMap() {
  const std::shared_ptr<const Model> model = slot_.installed();
  std::lock_guard<std::mutex> lock(map_mutex_);
  if (!model || !model->map || model->map == published_map_) return;
  published_map_ = model->map;
  ROS_INFO("%s", publisher_.publishMap(*model->map, "the learnt map").c_str());
}

bool NodeLearning::setTrackingLost(bool lost) { return tracking_lost_.exchange(lost) != lost; }

void NodeLearning::flush() {
  if (std::shared_ptr<const Model> model = learner_->flush()) install(std::move(model));
}

bool NodeLearning::learnFrom(const InputFrame& in, bool color_rectified, std::string* why) {
  const std::string camera_frame = in.color->header.frame_id;
  std::optional<Pose> map_from_camera;
  if (tracking_lost_) {
    *why = "tracking_lost is true";
  } else if (camera_frame.empty()) {
    *why = "the colour image has an empty frame_id";
  } else {
    map_from_camera = publisher_.slamPose(camera_frame, in.color->header.stamp, options_.learn_max_tf_gap, why);
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    learning_ = map_from_camera.has_value();
    if (!learning_) why_not_ = *why;
  }
  if (!map_from_camera) {
    flush();  // relocalizing from now on: what is learnt so far goes into the model first
    return false;
  }
  // The learnt model's world is the model's frame (map_from_model places it in map_frame).
  const Pose model_from_camera = options_.mapFromModel().inverse() * *map_from_camera;
  bool keyframe = false;
  const auto make_frame = [&in, color_rectified] {
    return frameFromMessages(*in.color, *in.info, in.depth.get(), color_rectified);
  };
  if (std::shared_ptr<const Model> model = learner_->addFrame(make_frame, model_from_camera.matrix(), &keyframe))
    install(std::move(model));
  if (keyframe) {
    ROS_DEBUG("learning: keyframe at %f", in.color->header.stamp.toSec());
    if (!first_keyframe_logged_.exchange(true))
      ROS_INFO("learning: first keyframe (image of %.3f)", in.color->header.stamp.toSec());
  }
  return true;
}

void NodeLearning::advertise(::ros::NodeHandle& services) {
  save_srv_ = services.advertiseService("save_model", &NodeLearning::saveService, this);
  reset_srv_ = services.advertiseService("reset_model", &NodeLearning::resetService, this);
}

bool NodeLearning::saveService(btrf_relocalization::SaveModel::Request& req,
                               btrf_relocalization::SaveModel::Response& res) {
  try {
    res.message = save(req.path);
    res.success = true;
    ROS_INFO("~save_model: %s", res.message.c_str());
  } catch (const std::exception& e) {
    res.success = false;
    res.message = std::string("cannot save the learnt model: ") + e.what();
    ROS_WARN("~save_model: %s", res.message.c_str());
  }
  return true;
}

bool NodeLearning::resetService(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  try {
    res.message = reset();
    res.success = true;
    ROS_INFO("~reset_model: %s", res.message.c_str());
  } catch (const std::exception& e) {
    res.success = false;
    res.message = e.what();
  }
  return true;
}

std::string NodeLearning::save(const std::string& path) {
  if (path.empty()) throw Error("the path is empty");
  const Model model = learner_->snapshot();
  saveModel(model, path, true);  // each file atomic: temporary file, then rename
  // The learnt model's world is the node's model frame: map_from_model places it, in a set of models too.
  const Pose map_from_model = options_.mapFromModel();
  const bool placed = !map_from_model.matrix().isIdentity(1e-12);
  if (placed) writePlacement(placementPathFor(path), map_from_model);
  const LiveLearner::Status s = learner_->status();
  std::ostringstream m;
  m << "saved " << path << (placed ? " and its placement (map_from_model)" : "") << " (" << model.describe()
    << "): " << s.keyframes << " keyframes, "
    << s.adapter.leaves_filled << " of " << s.adapter.leaves_total << " leaves filled"
    << (s.retrained_in_use ? " (a structure retrained on the kept keyframes)" : "");
  return m.str();
}

std::string NodeLearning::reset() {
  const LiveLearner::Status before = learner_->status();
  {
    std::lock_guard<std::mutex> processing(process_mutex_);  // not between a frame's learning and its swap
    install(learner_->reset());
  }
  std::ostringstream m;
  m << "emptied " << before.adapter.leaves_filled << " leaves (" << before.keyframes << " keyframes forgotten)";
  return m.str();
}

void NodeLearning::diagnose(diagnostic_updater::DiagnosticStatusWrapper& status) const {
  const LiveLearner::Status l = learner_->status();
  bool learning = false;
  std::string why;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    learning = learning_;
    why = why_not_;
  }
  status.add("learning", learning ? std::string("yes (SLAM pose in tf)") : "no: " + why);
  status.add("learn structure", structure_.empty() ? std::string("(trained from the keyframes)") : structure_);
  status.add("keyframes added", l.keyframes);
  status.add("keyframe cap reached", l.capped);
  status.add("leaves filled", l.adapter.leaves_filled);
  status.add("leaves total", l.adapter.leaves_total);
  status.add("leaves waiting for an update", l.adapter.leaves_dirty);
  status.add("samples held", l.adapter.samples);
  status.add("reservoir MB", 1e-6 * static_cast<double>(l.adapter.bytes));
  status.add("model swaps", l.swaps);
  status.add("last swap age s", l.last_swap_age_s);
  status.add("keyframes kept for retraining", l.stored_keyframes);
  status.add("kept keyframes MB", 1e-6 * static_cast<double>(l.stored_bytes));
  status.add("retraining", l.retraining);
  status.add("retrains", l.retrains);
  status.add("retrains adopted", l.retrains_adopted);
  status.add("retrained structure in use", l.retrained_in_use);
  status.add("last retrain s", l.last_retrain_s);
  status.add("last retrain age s", l.last_retrain_age_s);
  status.add("last retrain", l.last_retrain);
  status.add("calibration", l.calibrated ? "fitted on " + std::to_string(l.calibration_samples) + " held-out poses"
                                         : std::string("the structure's (none fitted yet)"));
  status.add("keypoint map points", static_cast<long>(l.keypoints));
  status.add("map points", static_cast<long>(l.map_points));
  status.add("map keyframes", static_cast<long>(l.mapped_keyframes));  // in the last map built
}

}  // namespace ros
}  // namespace btrf
