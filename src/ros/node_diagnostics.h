#pragma once
// The node's /diagnostics (the "relocalizer" status, once a second): what is loaded, the input, rate, latency and
// success over diagnostics_window, frames dropped, the accepted poses of each model of a set, the learning lines
// (NodeLearning), and the summary level. It also keeps those counts: record() after each processed frame.
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/ros.h>

#include "btrf/learning/model_slot.h"
#include "btrf/ros/node_options.h"
#include "btrf/ros/statistics.h"
#include "frame_input.h"
#include "node_learning.h"

namespace btrf {
namespace ros {

class NodeDiagnostics {
 public:
  // Everything given outlives this object; learning may be null; dropped: the frames the worker dropped so far.
  NodeDiagnostics(const NodeOptions& options, const ModelSlot& model, const FrameInput& input,
                  const NodeLearning* learning, std::function<long()> dropped);
  ~NodeDiagnostics() { stop(); }
  // Publishes on nh's /diagnostics under name, from a timer of timer_nh's.
  void start(::ros::NodeHandle& nh, ::ros::NodeHandle& pnh, ::ros::NodeHandle& timer_nh, const std::string& name);
  void stop() { timer_.stop(); }  // waits for an update in progress
  // A processed frame (thread-safe); model: the model of a set whose pose it is (empty: one model).
  void record(bool success, double latency_ms, double total_ms, const std::string& model);

 private:
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& status);

  const NodeOptions& options_;
  const ModelSlot& model_;
  const FrameInput& input_;
  const NodeLearning* learning_;
  std::function<long()> dropped_;
  ProcessingStatistics statistics_;
  std::mutex mutex_;                              // poses_per_model_
  std::map<std::string, long> poses_per_model_;  // several models: the accepted poses of each
  std::unique_ptr<diagnostic_updater::Updater> updater_;
  ::ros::WallTimer timer_;
};

}  // namespace ros
}  // namespace btrf
