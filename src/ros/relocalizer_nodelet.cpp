// RelocalizerNodelet: FrameInput -> LatestFrameSlot -> worker -> ModelSlot's relocalizer -> PosePublisher; serves
// ~relocalize, ~load_model, dynamic_reconfigure and /diagnostics. With ~learn, the worker feeds the frames with
// a SLAM pose in tf to a LiveLearner and swaps its refilled forest into the ModelSlot (~save_model, ~reset_model).
#include <pthread.h>

#include <atomic>
#include <iomanip>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include <dynamic_reconfigure/server.h>
#include <nodelet/nodelet.h>
#include <ros/callback_queue.h>
#include <boost/make_shared.hpp>
#include <boost/thread/recursive_mutex.hpp>
#include <pluginlib/class_list_macros.hpp>

#include <btrf_relocalization/LoadModel.h>
#include <btrf_relocalization/Relocalize.h>
#include <btrf_relocalization/RelocalizerConfig.h>
#include <std_msgs/Bool.h>

#include "btrf/error.h"
#include "btrf/learning/model_slot.h"
#include "btrf/pipeline/options_table.h"
#include "btrf/ros/conversions.h"
#include "btrf/util/allocator.h"
#include "btrf/ros/latest_frame_slot.h"
#include "btrf/ros/relocalizer_nodelet.h"
#include "frame_input.h"
#include "lazy_subscription.h"
#include "node_diagnostics.h"
#include "node_learning.h"
#include "pose_publisher.h"

namespace btrf {
namespace ros {
using Config = btrf_relocalization::RelocalizerConfig;
inline double ageSeconds(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

namespace {
constexpr double kLazyLingerS = 2.0;  // lazy subscription: the cameras stay subscribed this long after a request
}  // namespace

class RelocalizerNodelet : public nodelet::Nodelet {
 public:
  ~RelocalizerNodelet() override;

 private:
  using Slot = LatestFrameSlot<InputFrame>;

  void onInit() override;
  void loadInitialModel();
  // ~ready (latched std_msgs/Bool): true once a frame that arrives now is used (a model loaded, or learning, and
  // the cameras set up); what feeds the node (evaluate_bag.launch's player, the rostests) waits for it.
  void publishReady();
  void advertiseServices();
  void onFrame(const InputFrame& frame);
  void onTrackingLost(bool lost);
  bool relocalizeService(btrf_relocalization::Relocalize::Request& req, btrf_relocalization::Relocalize::Response& res);
  bool loadModelService(btrf_relocalization::LoadModel::Request& req, btrf_relocalization::LoadModel::Response& res);
  void reconfigureCallback(Config& config, uint32_t level);
  void workerLoop();
  // One frame at a time (worker and service share it); publishes and caches the outcome.
  // learn: the worker's call (a frame with a SLAM pose is learnt from, not relocalized); false: the service's.
  Outcome process(const Slot::Entry& entry, bool learn = false);
  bool isFresh(const Slot::Entry& e) const { return ageSeconds(e.received) <= options_.max_frame_age; }
  void forgetOutcome() {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    last_outcome_.reset();  // a frame relocalized with the old model or knobs is no answer for the new ones
  }

  NodeOptions options_;  // fixed after onInit (max_rate_hz lives in rate_)
  std::unique_ptr<ModelSlot> model_;
  std::unique_ptr<RateLimiter> rate_;
  std::unique_ptr<PosePublisher> publisher_;
  Slot slot_;
  std::mutex process_mutex_;  // one relocalization at a time
  std::mutex cache_mutex_;
  std::optional<Outcome> last_outcome_;
  std::thread worker_;
  // The services wait for frames: they run on a queue and thread of their own, so that a waiting call never
  // holds a thread that the image callbacks need.
  ::ros::CallbackQueue service_queue_;
  std::unique_ptr<::ros::AsyncSpinner> service_spinner_;
  ::ros::ServiceServer relocalize_srv_, load_model_srv_;
  ::ros::Publisher ready_pub_;
  std::thread map_thread_;                // the first ~map_cloud (onInit)
  std::mutex map_mutex_;                  // one ~map_cloud at a time
  std::atomic<int> map_generation_{0};    // ~load_model calls: a later model's map is not replaced by an older one
  std::atomic<bool> initialized_{false};  // onInit has set everything up (~ready may say true)
  // Live learning (~learn): null when off.
  std::unique_ptr<NodeLearning> learning_;
  std::atomic<bool> relocalize_next_{false};  // on_demand and learning: tracking_lost asked for a relocalization
  // Lazy subscription: on when ~lazy_subscribe and not learning (learning takes every frame).
  std::unique_ptr<LazySubscription> lazy_;
  std::unique_ptr<NodeDiagnostics> diagnostics_;  // /diagnostics
  boost::recursive_mutex reconfigure_mutex_;  // the server's own
  std::unique_ptr<dynamic_reconfigure::Server<Config>> reconfigure_server_;
  // Last: destroyed first, so that no subscriber callback runs into the slot or the cache being destroyed.
  std::unique_ptr<FrameInput> input_;
};

RelocalizerNodelet::~RelocalizerNodelet() {
  // The timers' callbacks use input_ (destroyed first): stop() waits for a callback in progress.
  if (lazy_) lazy_->stop();
  if (diagnostics_) diagnostics_->stop();
  slot_.stop();
  if (service_spinner_) service_spinner_->stop();
  if (worker_.joinable()) worker_.join();
  if (map_thread_.joinable()) map_thread_.join();
  // The learner's training thread installs into model_ and publishes with publisher_: it ends while they exist.
  if (learning_) learning_->stop();
}

void RelocalizerNodelet::onInit() {
  // Process-wide: in a nodelet manager the other nodelets get the same malloc thresholds (btrf/util/allocator.h).
  configureAllocator();
  std::vector<std::string> unknown;
  PipelineOptions pipeline;
  try {
    readParameters(getPrivateNodeHandle(), &options_, &pipeline, &unknown);
  } catch (const std::exception& e) {
    NODELET_FATAL("invalid parameter, the relocalizer does not start: %s", e.what());
    throw;
  }
  for (const std::string& name : unknown) NODELET_WARN("unknown parameter ~%s ignored (a typo?)", name.c_str());
  // Advertised first (false), so that a client that waits for true connects while the model loads.
  ready_pub_ = getPrivateNodeHandle().advertise<std_msgs::Bool>("ready", 1, /*latch=*/true);
  publishReady();
  if (options_.startup_delay > 0.0) {
    NODELET_WARN("startup_delay: waiting %g s before loading the model (~ready stays false)", options_.startup_delay);
    std::this_thread::sleep_for(std::chrono::duration<double>(options_.startup_delay));
  }
  model_ = std::make_unique<ModelSlot>(pipeline);
  rate_ = std::make_unique<RateLimiter>(options_.max_rate_hz);
  publisher_ = std::make_unique<PosePublisher>(getMTNodeHandle(), getMTPrivateNodeHandle(), options_);
  if (options_.learn) {
    learning_ =
        std::make_unique<NodeLearning>(options_, *model_, *publisher_, process_mutex_, [this] { forgetOutcome(); });
    slot_.setCapacity(static_cast<size_t>(options_.learn_frame_backlog));  // every frame learnt or relocalized
  } else {
    loadInitialModel();
  }
  reconfigure_server_ =
      std::make_unique<dynamic_reconfigure::Server<Config>>(reconfigure_mutex_, getPrivateNodeHandle());
  // The server starts from the cfg's defaults overridden by the parameter server (and clamped to the cfg's
  // ranges): give it the values in use first, so that the first callback changes nothing.
  reconfigure_server_->updateConfig(toConfig(options_, pipeline));
  reconfigure_server_->setCallback(
      boost::bind(&RelocalizerNodelet::reconfigureCallback, this, boost::placeholders::_1, boost::placeholders::_2));
  // The RGB-only pipeline needs no depth: with ~use_depth false or an RGB model at start, depth is not
  // subscribed to and colour + camera_info are synchronized alone.
  const std::shared_ptr<const Relocalizer> r = model_->relocalizer();
  lazy_ = std::make_unique<LazySubscription>(options_.lazy_subscribe && !learning_,
                                             options_.mode == Mode::kContinuous, kLazyLingerS, [this] {
                                               return options_.publish_tf || publisher_->outputSubscribers() > 0;
                                             });
  input_ = std::make_unique<FrameInput>(
      getMTNodeHandle(), getMTPrivateNodeHandle(), options_, options_.use_depth && !(r && !r->needsDepth()),
      /*subscribe_now=*/!lazy_->enabled() || lazy_->needed(), [this](const InputFrame& f) { onFrame(f); },
      [this](bool lost) { onTrackingLost(lost); });
  ::ros::NodeHandle nh(getNodeHandle()), pnh(getPrivateNodeHandle()), timers(getMTNodeHandle());
  lazy_->start(*input_, timers);  // from now on the callbacks (un)subscribe: input_ exists
  // Before anything can process a frame (the services, the worker): process() records into it.
  diagnostics_ = std::make_unique<NodeDiagnostics>(options_, *model_, *input_, learning_.get(),
                                                   [this] { return static_cast<long>(slot_.dropped()); });
  diagnostics_->start(nh, pnh, timers, getName());
  advertiseServices();  // after input_: the services ask it what arrives
  if (lazy_->enabled()) {
    if (options_.mode == Mode::kOnDemand)
      NODELET_INFO("lazy_subscribe: the cameras are subscribed to only while a relocalization is pending "
                   "(~relocalize, tracking_lost) and %g s after", kLazyLingerS);
    else
      NODELET_INFO("lazy_subscribe: the cameras are subscribed to only while publish_tf is true or ~pose, ~result "
                   "or ~inliers has a subscriber (or ~relocalize waits)");
  }
  worker_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "btrf_worker");
    workerLoop();
  });
  const std::string tf = !options_.publish_tf          ? "off"
                         : options_.odom_frame.empty() ? options_.map_frame + " -> camera"
                                                       : options_.map_frame + " -> " + options_.odom_frame;
  NODELET_INFO("relocalizer ready: mode %s, %s, tf %s", modeName(options_.mode), input_->describe().c_str(),
               tf.c_str());
  NODELET_INFO("options: %s", describeOptions(pipeline, r ? r->kind() : ModelKind::kRgbd).c_str());
  initialized_ = true;
  publishReady();
  // ~map_cloud off the start-up path (reading the map again takes about 0.5 s for 1.1 million points): frames are
  // relocalized meanwhile. A ~load_model meanwhile publishes its own map, and this one is then not sent.
  if (model_->relocalizer() && !learning_)  // learning: the learnt map, each time a retraining builds it
    map_thread_ = std::thread([this, path = model_->path(), generation = map_generation_.load()] {
      try {
        std::lock_guard<std::mutex> lock(map_mutex_);
        if (map_generation_ == generation) NODELET_INFO("%s", publisher_->publishMap(path).c_str());
      } catch (const std::exception& e) {
        NODELET_WARN("~map_cloud: %s", e.what());
      }
    });
}

void RelocalizerNodelet::publishReady() {
  std_msgs::Bool ready;
  ready.data = initialized_ && model_ && input_ && (learning_ || model_->relocalizer() != nullptr);
  ready_pub_.publish(ready);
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
  if (learning_) learning_->advertise(services);  // ~save_model, ~reset_model
  service_spinner_ = std::make_unique<::ros::AsyncSpinner>(1, &service_queue_);
  service_spinner_->start();
}

void RelocalizerNodelet::onFrame(const InputFrame& frame) {
  const bool continuous = options_.mode == Mode::kContinuous;
  const bool have_model = model_->relocalizer() != nullptr;
  if (continuous && !have_model)
    NODELET_WARN_THROTTLE(10.0, "frames arrive but no model is loaded: %s", model_->status().c_str());
  InputFrame job = frame;
  job.relocalize = continuous && have_model && rate_->allows(frame.color->header.stamp);
  // Learning: every frame goes to the worker (which learns from it or, without a SLAM pose, relocalizes it when
  // job.relocalize says so); it only looks up tf and adds the keyframes, so it keeps up.
  slot_.offer(job, job.relocalize || learning_);
}

void RelocalizerNodelet::onTrackingLost(bool lost) {
  if (learning_) {
    if (learning_->setTrackingLost(lost))
      NODELET_INFO("tracking_lost %s: %s", lost ? "true" : "false",
                   lost ? "learning stops, relocalizing with what was learnt" : "learning from the SLAM pose again");
    if (lost && options_.mode == Mode::kOnDemand) relocalize_next_ = true;
  }
  if (!lost) return;
  if (options_.mode == Mode::kContinuous) {
    NODELET_DEBUG("tracking lost: already relocalizing every frame (continuous mode)");
    return;
  }
  lazy_->triggerPending();  // subscribed until the trigger's frame is processed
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
    if (!entry || !isFresh(*entry)) {
      const LazySubscription::Waiting waiting(*lazy_);  // subscribed while this call waits (and kLazyLingerS after)
      entry = slot_.waitNewer(entry ? entry->seq : 0, std::chrono::duration<double>(timeout));
    }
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
      << std::fixed << std::setprecision(1) << 100.0 * outcome.result.inlier_ratio << " %), " << outcome.result.total_ms
      << " ms";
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
      input_->resetCameraCheck();
      forgetOutcome();
      {
        std::lock_guard<std::mutex> lock(map_mutex_);
        ++map_generation_;
        NODELET_INFO("%s", publisher_->publishMap(req.path).c_str());
      }
      publishReady();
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
      process(entry, true);
    } catch (const std::exception& e) {
      NODELET_WARN_THROTTLE(5.0, "processing a frame failed: %s", e.what());
    }
    lazy_->triggerServed();
  }
}

Outcome RelocalizerNodelet::process(const Slot::Entry& entry, bool learn) {
  std::lock_guard<std::mutex> processing(process_mutex_);
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    if (last_outcome_ && last_outcome_->seq == entry.seq) return *last_outcome_;  // already answered
  }
  const InputFrame& in = entry.job;
  const std::string camera_frame = in.color->header.frame_id;
  Outcome outcome = publisher_->failed(entry.seq, in.color->header.stamp, camera_frame, "");
  if (learning_ && learn) {
    std::string why;
    try {
      if (learning_->learnFrom(in, input_->colorRectified(), &why)) {  // a learning frame: not relocalized, nothing published
        outcome.result.failure_reason = "learning frame";
        return outcome;
      }
    } catch (const std::exception& e) {
      NODELET_WARN_THROTTLE(5.0, "learning from a frame failed: %s", e.what());
      outcome.result.failure_reason = std::string("learning failed: ") + e.what();
      return outcome;
    }
    // Without a SLAM pose: relocalized when continuous mode (and max_rate_hz) or a tracking_lost trigger says so.
    if (!in.relocalize && !relocalize_next_.exchange(false)) {
      outcome.result.failure_reason = "not relocalized (on_demand)";
      return outcome;
    }
  }
  if (learning_ && !learn) learning_->flush();  // ~relocalize: with everything learnt so far
  const std::shared_ptr<const Relocalizer> relocalizer = model_->relocalizer();
  try {
    if (!relocalizer) throw Error("no model loaded: " + model_->status());
    if (camera_frame.empty()) throw Error("the colour image has an empty frame_id: the pose would have no frame");
    const RgbdFrame frame = frameFromMessages(*in.color, *in.info, in.depth.get(), input_->colorRectified());
    input_->checkOnce(in, frame.camera, relocalizer->camera());  // process_mutex_: one thread at a time
    std::string prior_note;
    const std::optional<PosePrior> prior = publisher_->takePrior(camera_frame, in.color->header.stamp, &prior_note);
    if (!prior_note.empty()) NODELET_WARN("%s", prior_note.c_str());
    publisher_->fill(relocalizer->relocalize(frame, prior ? &*prior : nullptr), &outcome);
  } catch (const Error& e) {
    outcome.result.failure_reason = e.what();
  }
  publisher_->publish(&outcome, slot_.dropped());
  diagnostics_->record(outcome.result.success, outcome.result.latency_ms, outcome.result.total_ms,
                       outcome.result.model);
  std::lock_guard<std::mutex> lock(cache_mutex_);
  last_outcome_ = outcome;
  return outcome;
}

boost::shared_ptr<nodelet::Nodelet> makeRelocalizerNodelet() {
  return boost::make_shared<RelocalizerNodelet>();
}

}  // namespace ros
}  // namespace btrf

PLUGINLIB_EXPORT_CLASS(btrf::ros::RelocalizerNodelet, nodelet::Nodelet)
