#include "node_diagnostics.h"

namespace btrf {
namespace ros {

NodeDiagnostics::NodeDiagnostics(const NodeOptions& options, const ModelSlot& model, const FrameInput& input,
                                 const NodeLearning* learning, std::function<long()> dropped)
    : options_(options), model_(model), input_(input), learning_(learning), dropped_(std::move(dropped)) {
  statistics_.setWindow(options_.diagnostics_window);
}

void NodeDiagnostics::start(::ros::NodeHandle& nh, ::ros::NodeHandle& pnh, ::ros::NodeHandle& timer_nh,
                            const std::string& name) {
  updater_ = std::make_unique<diagnostic_updater::Updater>(nh, pnh, name);
  updater_->setHardwareID("none");
  updater_->add("relocalizer", this, &NodeDiagnostics::diagnose);
  timer_ = timer_nh.createWallTimer(::ros::WallDuration(1.0), [this](const ::ros::WallTimerEvent&) {
    try {
      updater_->update();
    } catch (const std::exception& e) {
      ROS_WARN_THROTTLE(30.0, "diagnostics: %s", e.what());
    }
  });
}

void NodeDiagnostics::record(bool success, double latency_ms, double total_ms, const std::string& model) {
  statistics_.add(success, latency_ms, total_ms);
  if (!success || model.empty()) return;
  std::lock_guard<std::mutex> lock(mutex_);
  ++poses_per_model_[model];
}

void NodeDiagnostics::diagnose(diagnostic_updater::DiagnosticStatusWrapper& status) {
  const ProcessingStatistics::Summary s = statistics_.summary();
  const bool loaded = model_.relocalizer() != nullptr;
  const std::string input = input_.diagnosis();
  status.add("model loaded", loaded);
  status.add("model", loaded ? model_.path() : model_.status());
  status.add("mode", modeName(options_.mode));
  status.add("input", input);
  addToStatus(s, &status);
  status.add("frames dropped", dropped_());
  {
    std::lock_guard<std::mutex> lock(mutex_);
    long all = 0;
    for (const auto& [name, n] : poses_per_model_) all += n;
    std::string per;
    for (const auto& [name, n] : poses_per_model_)
      per += (per.empty() ? "" : ", ") + name + " " + std::to_string(n) + " (" + std::to_string(100 * n / all) + " %)";
    if (all > 0) status.add("poses per model", per);
  }
  if (learning_) learning_->diagnose(status);
  status.add("subscribed to the cameras", input_.subscribed());
  if (loaded && !input_.subscribed())
    status.summary(diagnostic_msgs::DiagnosticStatus::OK,
                   options_.mode == Mode::kContinuous
                       ? "idle: publish_tf is false and nobody subscribes to an output (lazy_subscribe)"
                       : "waiting for a trigger (not subscribed to the cameras: lazy_subscribe)");
  else
    summarize(loaded, options_.mode == Mode::kContinuous, s, input, &status);
}

}  // namespace ros
}  // namespace btrf
