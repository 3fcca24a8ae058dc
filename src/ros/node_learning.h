#pragma once
// The node's side of live learning (~learn; the learner itself is btrf::LiveLearner, learning/live_learner.h): the
// SLAM pose of each frame from tf, the learner's models into the ModelSlot, the learnt map on ~map_cloud,
// ~save_model and ~reset_model, tracking_lost, and the learning lines of /diagnostics.
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include <btrf_relocalization/SaveModel.h>
#include <diagnostic_updater/DiagnosticStatusWrapper.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>

#include "btrf/learning/live_learner.h"
#include "btrf/learning/model_slot.h"
#include "btrf/ros/node_options.h"
#include "frame_input.h"
#include "pose_publisher.h"

namespace btrf {
namespace ros {

class NodeLearning {
 public:
  // slot and publisher outlive this object. process_mutex: held by the node while it processes a frame (a
  // retrained model is installed between two frames); installed: called after each install (the node forgets its
  // cached outcome). Loads options.learn_structure (or options.model); throws btrf::Error (logged) when it cannot.
  NodeLearning(const NodeOptions& options, ModelSlot& slot, PosePublisher& publisher, std::mutex& process_mutex,
               std::function<void()> installed);
  ~NodeLearning();  // stop()
  void stop();      // ends the learner's training thread

  // A frame from the worker: true when it was learnt from (a SLAM pose in tf, tracking not lost); false with the
  // reason in *why when it is to be relocalized (what was learnt so far is installed first). Throws btrf::Error for
  // a frame that cannot be learnt. color_rectified: FrameInput::colorRectified().
  bool learnFrom(const InputFrame& in, bool color_rectified, std::string* why);
  // Everything learnt so far into the slot (before a ~relocalize call).
  void flush();
  // tracking_lost from the SLAM; returns true when it changed.
  bool setTrackingLost(bool lost);
  // ~save_model and ~reset_model on `services` (the node's private handle with its service queue).
  void advertise(::ros::NodeHandle& services);
  // What they do: a line for the response; throw btrf::Error.
  std::string save(const std::string& path);
  std::string reset();
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& status) const;

 private:
  void install(std::shared_ptr<const Model> model);
  bool saveService(btrf_relocalization::SaveModel::Request& req, btrf_relocalization::SaveModel::Response& res);
  bool resetService(std_srvs::Trigger::Request& req, std_srvs::Trigger::Response& res);
  void publishLearntMap();  // ~map_cloud: the installed model's map, when it is not the one published

  const NodeOptions options_;
  ModelSlot& slot_;
  PosePublisher& publisher_;
  std::mutex& process_mutex_;
  std::function<void()> installed_;
  std::string structure_;  // the structure's path; empty: trained from the keyframes
  std::unique_ptr<LiveLearner> learner_;
  std::atomic<bool> tracking_lost_{false};
  mutable std::mutex mutex_;  // why_not_, learning_
  std::string why_not_ = "no frame yet";
  bool learning_ = false;
  std::atomic<bool> first_keyframe_logged_{false};
  std::atomic<bool> stopped_{false};
  std::mutex map_mutex_;
  std::shared_ptr<const MapCloud> published_map_;
  ::ros::ServiceServer save_srv_, reset_srv_;
};

}  // namespace ros
}  // namespace btrf
