// RelocalizerNodelet: FrameInput -> LatestFrameSlot -> worker -> ModelSlot's relocalizer -> PosePublisher; serves
// ~relocalize, ~load_model, dynamic_reconfigure and /diagnostics.
#include <iomanip>
#include <optional>
#include <sstream>
#include <thread>

#include <boost/make_shared.hpp>
#include <boost/thread/recursive_mutex.hpp>
#include <diagnostic_updater/diagnostic_updater.h>
#include <dynamic_reconfigure/server.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/callback_queue.h>

#include <btrf_relocalization/LoadModel.h>
#include <btrf_relocalization/Relocalize.h>
#include <btrf_relocalization/RelocalizerConfig.h>

#include "btrf/error.h"
#include "btrf/pipeline/options_table.h"
#include "btrf/ros/conversions.h"
#include "btrf/ros/latest_frame_slot.h"
#include "btrf/ros/relocalizer_nodelet.h"
#include "btrf/ros/statistics.h"
#include "frame_input.h"
#include "model_slot.h"
#include "pose_publisher.h"

namespace btrf {
namespace ros {
using Config = btrf_relocalization::RelocalizerConfig;
inline double secondsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

class RelocalizerNodelet : public nodelet::Nodelet {
 public:
  ~RelocalizerNodelet() override;

 private:
  using Slot = LatestFrameSlot<InputFrame>;

  void onInit() override;
  void loadInitialModel();
  void advertiseServices();
  void startDiagnostics();
  void onFrame(const InputFrame& frame);
  void onTrackingLost();
  bool relocalizeService(btrf_relocalization::Relocalize::Request& req, btrf_relocalization::Relocalize::Response& res);
  bool loadModelService(btrf_relocalization::LoadModel::Request& req, btrf_relocalization::LoadModel::Response& res);
  void reconfigureCallback(Config& config, uint32_t level);
  void workerLoop();
  // One frame at a time (worker and service share it); publishes and caches the outcome.
  Outcome process(const Slot::Entry& entry);
  void checkCameraOnce(const sensor_msgs::CameraInfo& info, const CameraModel& frame_camera, const Relocalizer& r);
  bool isFresh(const Slot::Entry& e) const { return secondsSince(e.received) <= options_.max_frame_age; }
  void forgetOutcome() {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    last_outcome_.reset();  // a frame relocalized with the old model or knobs is no answer for the new ones
  }
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& status);

  NodeOptions options_;  // fixed after onInit (max_rate_hz lives in rate_)
  std::unique_ptr<ModelSlot> model_;
  std::unique_ptr<RateLimiter> rate_;
  std::unique_ptr<PosePublisher> publisher_;
  std::atomic<bool> camera_checked_{false};
  Slot slot_;
  std::mutex process_mutex_;  // one relocalization at a time
  std::mutex cache_mutex_;
  std::optional<Outcome> last_outcome_;
  std::thread worker_;
  ProcessingStatistics statistics_;
  // The services wait for frames: they run on a queue and thread of their own, so that a waiting call never
  // holds a thread that the image callbacks need.
  ::ros::CallbackQueue service_queue_;
  std::unique_ptr<::ros::AsyncSpinner> service_spinner_;
  ::ros::ServiceServer relocalize_srv_, load_model_srv_;
  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;
  ::ros::WallTimer diagnostics_timer_;
  boost::recursive_mutex reconfigure_mutex_;  // the server's own
  std::unique_ptr<dynamic_reconfigure::Server<Config>> reconfigure_server_;
  // Last: destroyed first, so that no subscriber callback runs into the slot or the cache being destroyed.
  std::unique_ptr<FrameInput> input_;
};

RelocalizerNodelet::~RelocalizerNodelet() {
  slot_.stop();
  if (service_spinner_) service_spinner_->stop();
  if (worker_.joinable()) worker_.join();
}

void RelocalizerNodelet::onInit() {
  std::vector<std::string> unknown;
  PipelineOptions pipeline;
  try {
    readParameters(getPrivateNodeHandle(), &options_, &pipeline, &unknown);
  } catch (const std::exception& e) {
    NODELET_FATAL("invalid parameter, the relocalizer does not start: %s", e.what());
    throw;
  }
  for (const std::string& name : unknown) NODELET_WARN("unknown parameter ~%s ignored (a typo?)", name.c_str());
  statistics_.setWindow(options_.diagnostics_window);
  model_ = std::make_unique<ModelSlot>(pipeline);
  rate_ = std::make_unique<RateLimiter>(options_.max_rate_hz);
  loadInitialModel();
  publisher_ = std::make_unique<PosePublisher>(getMTNodeHandle(), getMTPrivateNodeHandle(), options_);
  if (model_->relocalizer()) NODELET_INFO("%s", publisher_->publishMap(model_->path()).c_str());
  reconfigure_server_ = std::make_unique<dynamic_reconfigure::Server<Config>>(reconfigure_mutex_,
                                                                             getPrivateNodeHandle());
  // The server starts from the cfg's defaults overridden by the parameter server (and clamped to the cfg's
  // ranges): give it the values in use first, so that the first callback changes nothing.
  reconfigure_server_->updateConfig(toConfig(options_, pipeline));
  reconfigure_server_->setCallback(boost::bind(&RelocalizerNodelet::reconfigureCallback, this,
                                               boost::placeholders::_1, boost::placeholders::_2));
  // The RGB-only pipeline needs no depth: with ~use_depth false or an RGB model at start, depth is not
  // subscribed to and colour + camera_info are synchronized alone.
  const std::shared_ptr<const Relocalizer> r = model_->relocalizer();
  input_ = std::make_unique<FrameInput>(
      getMTNodeHandle(), getMTPrivateNodeHandle(), options_, options_.use_depth && !(r && !r->needsDepth()),
      [this](const InputFrame& f) { onFrame(f); }, [this] { onTrackingLost(); });
  advertiseServices();  // after input_: the services ask it what arrives
  worker_ = std::thread([this] { workerLoop(); });
  startDiagnostics();
  const std::string tf = !options_.publish_tf          ? "off"
                         : options_.odom_frame.empty() ? options_.map_frame + " -> camera"
                                                       : options_.map_frame + " -> " + options_.odom_frame;
  NODELET_INFO("relocalizer ready: mode %s, %s, tf %s", modeName(options_.mode), input_->describe().c_str(),
               tf.c_str());
  NODELET_INFO("options: %s", describeOptions(pipeline, r ? r->kind() : ModelKind::kRgbd).c_str());
}

void RelocalizerNodelet::loadInitialModel() {
  std::string message;
  if (options_.model.empty()) {
    model_->setStatus("no model given (~model is empty); load one with ~load_model");
    NODELET_WARN("%s", model_->status().c_str());
  } else if (model_->load(options_.model, &message)) {
    NODELET_INFO("%s", message.c_str());
  } else {
    model_->setStatus(message + "; the relocalizer runs without a model until ~load_model succeeds");
    NODELET_ERROR("%s", model_->status().c_str());
  }
}

void RelocalizerNodelet::advertiseServices() {
  ::ros::NodeHandle services(getMTPrivateNodeHandle());
  services.setCallbackQueue(&service_queue_);
  relocalize_srv_ = services.advertiseService("relocalize", &RelocalizerNodelet::relocalizeService, this);
  load_model_srv_ = services.advertiseService("load_model", &RelocalizerNodelet::loadModelService, this);
  service_spinner_ = std::make_unique<::ros::AsyncSpinner>(1, &service_queue_);
  service_spinner_->start();
}

void RelocalizerNodelet::startDiagnostics() {
  diagnostics_ = std::make_unique<diagnostic_updater::Updater>(getNodeHandle(), getPrivateNodeHandle(), getName());
  diagnostics_->setHardwareID("none");
  diagnostics_->add("relocalizer", this, &RelocalizerNodelet::diagnose);
  diagnostics_timer_ = getMTNodeHandle().createWallTimer(::ros::WallDuration(1.0), [this](const ::ros::WallTimerEvent&) {
    try {
      diagnostics_->update();
    } catch (const std::exception& e) {
      NODELET_WARN_THROTTLE(30.0, "diagnostics: %s", e.what());
    }
  });
}

void RelocalizerNodelet::onFrame(const InputFrame& frame) {
  const bool continuous = options_.mode == Mode::kContinuous;
  const bool have_model = model_->relocalizer() != nullptr;
  if (continuous && !have_model)
    NODELET_WARN_THROTTLE(10.0, "frames arrive but no model is loaded: %s", model_->status().c_str());
  slot_.offer(frame, continuous && have_model && rate_->allows(frame.color->header.stamp));
}

void RelocalizerNodelet::onTrackingLost() {
  if (options_.mode == Mode::kContinuous) {
    NODELET_DEBUG("tracking lost: already relocalizing every frame (continuous mode)");
    return;
  }
  const std::optional<Slot::Entry> latest = slot_.latest();
  bool processed = false;
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    processed = latest && last_outcome_ && last_outcome_->seq == latest->seq;
  }
  const bool use_latest = latest && isFresh(*latest) && !processed;
  NODELET_INFO("tracking lost: relocalizing the %s frame", use_latest ? "last" : "next");
  if (use_latest)
    slot_.submit(*latest);
  else
    slot_.requestNext();
}

bool RelocalizerNodelet::relocalizeService(btrf_relocalization::Relocalize::Request& req,
                                           btrf_relocalization::Relocalize::Response& res) {
  res.pose.header.frame_id = options_.map_frame;
  try {
    if (!model_->relocalizer()) {
      res.message = "no model loaded: " + model_->status();
      return true;
    }
    const double timeout = req.timeout_s > 0.0 ? req.timeout_s : options_.relocalize_timeout;
    std::optional<Slot::Entry> entry = slot_.latest();
    if (!entry || !isFresh(*entry))
      entry = slot_.waitNewer(entry ? entry->seq : 0, std::chrono::duration<double>(timeout));
    if (!entry) {
      std::ostringstream s;
      s << "no synchronized frame within " << std::setprecision(3) << timeout << " s: " << input_->diagnosis();
      res.message = s.str();
      return true;
    }
    const Outcome outcome = process(*entry);
    res.success = outcome.result.success;
    res.inliers = outcome.result.inliers;
    if (!res.success) {
      res.message = outcome.result.failure_reason;
      return true;
    }
    res.pose = outcome.pose;
    std::ostringstream s;
    s << "relocalized the frame of " << outcome.result.header.stamp << ": " << outcome.result.inliers << " inliers ("
      << std::fixed << std::setprecision(1) << 100.0 * outcome.result.inlier_ratio << " %), "
      << outcome.result.total_ms << " ms";
    res.message = s.str();
  } catch (const std::exception& e) {
    res.success = false;
    res.message = std::string("internal error: ") + e.what();
    NODELET_WARN_THROTTLE(5.0, "~relocalize: %s", e.what());
  }
  return true;
}

bool RelocalizerNodelet::loadModelService(btrf_relocalization::LoadModel::Request& req,
                                          btrf_relocalization::LoadModel::Response& res) {
  try {
    res.success = model_->load(req.path, &res.message);
    if (res.success) {
      const std::shared_ptr<const Relocalizer> r = model_->relocalizer();
      if (r && !r->needsDepth() && input_->depthSubscribed()) res.message += " (depth is subscribed to but not used)";
      camera_checked_ = false;
      forgetOutcome();
      NODELET_INFO("%s", publisher_->publishMap(req.path).c_str());
    }
  } catch (const std::exception& e) {
    res.success = false;
    res.message = e.what();
  }
  if (res.success)
    NODELET_INFO("~load_model: %s", res.message.c_str());
  else
    NODELET_WARN("~load_model: %s", res.message.c_str());
  return true;
}

void RelocalizerNodelet::reconfigureCallback(Config& config, uint32_t) {
  try {
    NodeOptions node = options_;
    PipelineOptions pipeline = model_->options();
    const NodeOptions node_before = node;
    const PipelineOptions before = pipeline;
    try {
      applyConfig(config, &node, &pipeline);
      if (sameKnobs(node, pipeline, node_before, before)) return;
      model_->setOptions(pipeline);
    } catch (const std::exception& e) {
      NODELET_WARN("dynamic_reconfigure: rejected (%s); keeping the current values", e.what());
      config = toConfig(node_before, before);  // the server reports (and stores) what is in use
      return;
    }
    rate_->setRate(node.max_rate_hz);
    forgetOutcome();
    const std::shared_ptr<const Relocalizer> r = model_->relocalizer();
    NODELET_INFO("dynamic_reconfigure: max_rate_hz %g, %s (from the next frame)", node.max_rate_hz,
                 describeOptions(pipeline, r ? r->kind() : ModelKind::kRgbd).c_str());
  } catch (const std::exception& e) {
    NODELET_WARN("dynamic_reconfigure: %s", e.what());
  }
}

void RelocalizerNodelet::workerLoop() {
  Slot::Entry entry;
  while (slot_.takePending(&entry)) {
    try {
      process(entry);
    } catch (const std::exception& e) {
      NODELET_WARN_THROTTLE(5.0, "processing a frame failed: %s", e.what());
    }
  }
}

Outcome RelocalizerNodelet::process(const Slot::Entry& entry) {
  std::lock_guard<std::mutex> processing(process_mutex_);
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    if (last_outcome_ && last_outcome_->seq == entry.seq) return *last_outcome_;  // already answered
  }
  const InputFrame& in = entry.job;
  const std::string camera_frame = in.color->header.frame_id;
  Outcome outcome = publisher_->failed(entry.seq, in.color->header.stamp, camera_frame, "");
  const std::shared_ptr<const Relocalizer> relocalizer = model_->relocalizer();
  try {
    if (!relocalizer) throw Error("no model loaded: " + model_->status());
    if (camera_frame.empty()) throw Error("the colour image has an empty frame_id: the pose would have no frame");
    const RgbdFrame frame = frameFromMessages(*in.color, *in.info, in.depth.get());
    checkCameraOnce(*in.info, frame.camera, *relocalizer);
    publisher_->fill(relocalizer->relocalize(frame), &outcome);
  } catch (const Error& e) {
    outcome.result.failure_reason = e.what();
  }
  publisher_->publish(&outcome, slot_.dropped());
  statistics_.add(outcome.result.success, outcome.result.latency_ms, outcome.result.total_ms);
  std::lock_guard<std::mutex> lock(cache_mutex_);
  last_outcome_ = outcome;
  return outcome;
}

void RelocalizerNodelet::checkCameraOnce(const sensor_msgs::CameraInfo& info, const CameraModel& frame_camera,
                                         const Relocalizer& r) {
  if (camera_checked_.exchange(true)) return;
  const CameraNotes notes = cameraNotes(info, frame_camera, r.camera());
  if (!notes.info.empty()) NODELET_INFO("%s", notes.info.c_str());
  if (!notes.warning.empty()) NODELET_WARN("%s", notes.warning.c_str());
}

void RelocalizerNodelet::diagnose(diagnostic_updater::DiagnosticStatusWrapper& status) {
  const ProcessingStatistics::Summary s = statistics_.summary();
  const bool loaded = model_->relocalizer() != nullptr;
  const std::string input = input_->diagnosis();
  status.add("model loaded", loaded);
  status.add("model", loaded ? model_->path() : model_->status());
  status.add("mode", modeName(options_.mode));
  status.add("input", input);
  addToStatus(s, &status);
  status.add("frames dropped", slot_.dropped());
  summarize(loaded, options_.mode == Mode::kContinuous, s, input, &status);
}

boost::shared_ptr<nodelet::Nodelet> makeRelocalizerNodelet() {
  return boost::make_shared<RelocalizerNodelet>();
}

}  // namespace ros
}  // namespace btrf

PLUGINLIB_EXPORT_CLASS(btrf::ros::RelocalizerNodelet, nodelet::Nodelet)
