// RelocalizerNodelet: set-up, inputs, services and diagnostics. Processing and outputs are in
// relocalizer_output.cpp.
#include "btrf/ros/relocalizer_nodelet.h"

#include "btrf/rgb/rgb_model_file.h"

#include <chrono>
#include <iomanip>
#include <sstream>

#include <pluginlib/class_list_macros.hpp>

#include "btrf/forest/model_file.h"

namespace btrf {
namespace ros {
namespace {

double steadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string seconds(double s) {
  std::ostringstream out;
  out << std::setprecision(3) << s;
  return out.str();
}

bool sameKnobs(const btrf_relocalization::RelocalizerConfig& a, const btrf_relocalization::RelocalizerConfig& b) {
  return a.max_leaves == b.max_leaves && a.max_margin == b.max_margin &&
         a.descriptor_dc_weight == b.descriptor_dc_weight && a.num_hypotheses == b.num_hypotheses &&
         a.batch_size == b.batch_size && a.refine_iterations == b.refine_iterations &&
         a.inlier_threshold_m == b.inlier_threshold_m && a.rigidity_tolerance_m == b.rigidity_tolerance_m &&
         a.min_inliers == b.min_inliers && a.min_inlier_ratio == b.min_inlier_ratio && a.max_rate_hz == b.max_rate_hz;
}

}  // namespace

RelocalizerNodelet::~RelocalizerNodelet() {
  slot_.stop();
  if (service_spinner_) service_spinner_->stop();
  if (worker_.joinable()) worker_.join();
}

void RelocalizerNodelet::onInit() {
  std::vector<std::string> unknown;
  try {
    readParameters(getPrivateNodeHandle(), &options_, &core_options_, &unknown);
  } catch (const std::exception& e) {
    NODELET_FATAL("invalid parameter, the relocalizer does not start: %s", e.what());
    throw;
  }
  for (const std::string& name : unknown) NODELET_WARN("unknown parameter ~%s ignored (a typo?)", name.c_str());
  statistics_.setWindow(options_.diagnostics_window);
  start_s_ = steadySeconds();
  tf_buffer_ = std::make_unique<tf2_ros::Buffer>();
  tf_listener_ = std::make_unique<SampledTfListener>(tf_buffer_.get(), getMTNodeHandle());
  tf_broadcaster_ = std::make_unique<tf2_ros::TransformBroadcaster>();

  std::string message;
  if (options_.model.empty()) {
    model_status_ = "no model given (~model is empty); load one with ~load_model";
    NODELET_WARN("%s", model_status_.c_str());
  } else if (loadModel(options_.model, &message)) {
    NODELET_INFO("%s", message.c_str());
  } else {
    std::lock_guard<std::mutex> lock(model_mutex_);
    model_status_ = message + "; the relocalizer runs without a model until ~load_model succeeds";
    NODELET_ERROR("%s", model_status_.c_str());
  }

  advertise();
  startReconfigure();
  subscribe();
  worker_ = std::thread([this] { workerLoop(); });
  ::ros::NodeHandle& nh = getMTNodeHandle();
  if (options_.publish_tf && !options_.odom_frame.empty() && options_.tf_rate_hz > 0.0)
    tf_timer_ = nh.createTimer(::ros::Duration(1.0 / options_.tf_rate_hz), &RelocalizerNodelet::tfTimerCallback, this);
  watchdog_timer_ = nh.createWallTimer(::ros::WallDuration(1.0), &RelocalizerNodelet::watchdogCallback, this);
  diagnostics_ = std::make_unique<diagnostic_updater::Updater>(getNodeHandle(), getPrivateNodeHandle(), getName());
  diagnostics_->setHardwareID("none");
  diagnostics_->add("relocalizer", this, &RelocalizerNodelet::diagnose);
  diagnostics_timer_ = nh.createWallTimer(::ros::WallDuration(1.0), [this](const ::ros::WallTimerEvent&) {
    try {
      diagnostics_->update();
    } catch (const std::exception& e) {
      NODELET_WARN_THROTTLE(30.0, "diagnostics: %s", e.what());
    }
  });
  const std::string tf = !options_.publish_tf          ? "off"
                         : options_.odom_frame.empty() ? options_.map_frame + " -> camera"
                                                       : options_.map_frame + " -> " + options_.odom_frame;
  NODELET_INFO("relocalizer ready: mode %s, colour %s, depth %s, camera_info %s, %s sync, tf %s",
               modeName(options_.mode), color_sub_.getTopic().c_str(),
               depth_subscribed_ ? depth_sub_.getTopic().c_str() : "not subscribed (RGB only)",
               info_sub_.getTopic().c_str(), options_.exact_sync ? "exact" : "approximate", tf.c_str());
}

void RelocalizerNodelet::advertise() {
  ::ros::NodeHandle& pnh = getMTPrivateNodeHandle();
  pose_pub_ = pnh.advertise<geometry_msgs::PoseWithCovarianceStamped>("pose", 10);
  result_pub_ = pnh.advertise<btrf_relocalization::RelocalizationResult>("result", 10);
  inliers_pub_ = pnh.advertise<sensor_msgs::PointCloud2>("inliers", 2);
  ::ros::NodeHandle services(pnh);
  services.setCallbackQueue(&service_queue_);
  relocalize_srv_ = services.advertiseService("relocalize", &RelocalizerNodelet::relocalizeService, this);
  load_model_srv_ = services.advertiseService("load_model", &RelocalizerNodelet::loadModelService, this);
  service_spinner_ = std::make_unique<::ros::AsyncSpinner>(1, &service_queue_);
  service_spinner_->start();
}

void RelocalizerNodelet::subscribe() {
  ::ros::NodeHandle& nh = getMTNodeHandle();
  ::ros::NodeHandle& pnh = getMTPrivateNodeHandle();
  const uint32_t queue = static_cast<uint32_t>(options_.queue_size);
  image_transport_ = std::make_unique<image_transport::ImageTransport>(nh);
  color_sub_.subscribe(*image_transport_, "rgb/image", queue,
                       image_transport::TransportHints("raw", ::ros::TransportHints(), pnh));
  // The RGB-only pipeline needs no depth: with ~use_depth false or an RGB model at start, depth is not
  // subscribed to and colour + camera_info are synchronized alone.
  depth_subscribed_ = options_.use_depth && !rgbRelocalizer();
  if (depth_subscribed_)
    depth_sub_.subscribe(*image_transport_, "depth/image", queue,
                         image_transport::TransportHints("raw", ::ros::TransportHints(), pnh, "depth_image_transport"));
  info_sub_.subscribe(nh, "rgb/camera_info", queue);
  // Arrival times per topic, to say which input is missing when frames do not synchronize.
  color_sub_.registerCallback(boost::function<void(const sensor_msgs::ImageConstPtr&)>(
      [this](const sensor_msgs::ImageConstPtr&) { last_color_s_ = steadySeconds(); }));
  depth_sub_.registerCallback(boost::function<void(const sensor_msgs::ImageConstPtr&)>(
      [this](const sensor_msgs::ImageConstPtr&) { last_depth_s_ = steadySeconds(); }));
  info_sub_.registerCallback(boost::function<void(const sensor_msgs::CameraInfoConstPtr&)>(
      [this](const sensor_msgs::CameraInfoConstPtr&) { last_info_s_ = steadySeconds(); }));
  if (!depth_subscribed_) {
    if (options_.exact_sync) {
      exact_sync_rgb_ =
          std::make_unique<message_filters::Synchronizer<ExactPolicyRgb>>(ExactPolicyRgb(queue), color_sub_, info_sub_);
      exact_sync_rgb_->registerCallback(&RelocalizerNodelet::colorFrameCallback, this);
    } else {
      approx_sync_rgb_ = std::make_unique<message_filters::Synchronizer<ApproxPolicyRgb>>(ApproxPolicyRgb(queue),
                                                                                          color_sub_, info_sub_);
      if (options_.max_sync_interval > 0.0)
        approx_sync_rgb_->setMaxIntervalDuration(::ros::Duration(options_.max_sync_interval));
      approx_sync_rgb_->registerCallback(&RelocalizerNodelet::colorFrameCallback, this);
    }
  } else if (options_.exact_sync) {
    exact_sync_ = std::make_unique<message_filters::Synchronizer<ExactPolicy>>(ExactPolicy(queue), color_sub_,
                                                                               info_sub_, depth_sub_);
    exact_sync_->registerCallback(&RelocalizerNodelet::frameCallback, this);
  } else {
    approx_sync_ = std::make_unique<message_filters::Synchronizer<ApproxPolicy>>(ApproxPolicy(queue), color_sub_,
                                                                                 info_sub_, depth_sub_);
    if (options_.max_sync_interval > 0.0)
      approx_sync_->setMaxIntervalDuration(::ros::Duration(options_.max_sync_interval));
    approx_sync_->registerCallback(&RelocalizerNodelet::frameCallback, this);
  }
  tracking_lost_sub_ = nh.subscribe("tracking_lost", 1, &RelocalizerNodelet::trackingLostCallback, this);
}

void RelocalizerNodelet::frameCallback(const sensor_msgs::ImageConstPtr& color,
                                       const sensor_msgs::CameraInfoConstPtr& info,
                                       const sensor_msgs::ImageConstPtr& depth) {
  try {
    last_sync_s_ = steadySeconds();
    const bool continuous = options_.mode == Mode::kContinuous;
    const bool have_model = hasModel();
    if (continuous && !have_model) {
      std::lock_guard<std::mutex> lock(model_mutex_);
      NODELET_WARN_THROTTLE(10.0, "frames arrive but no model is loaded: %s", model_status_.c_str());
    }
    slot_.offer(Frame{color, info, depth}, continuous && have_model && rateAllows(color->header.stamp));
  } catch (const std::exception& e) {
    NODELET_WARN_THROTTLE(5.0, "frame callback: %s", e.what());
  }
}

void RelocalizerNodelet::colorFrameCallback(const sensor_msgs::ImageConstPtr& color,
                                            const sensor_msgs::CameraInfoConstPtr& info) {
  frameCallback(color, info, sensor_msgs::ImageConstPtr());
}

bool RelocalizerNodelet::rateAllows(const ::ros::Time& stamp) {
  std::lock_guard<std::mutex> lock(rate_mutex_);  // max_rate_hz may change (dynamic_reconfigure)
  if (options_.max_rate_hz <= 0.0) return true;
  const double period = 1.0 / options_.max_rate_hz;
  // 5 % slack for stamp jitter; a stamp going backwards (bag restarted) resets the limiter.
  if (!last_accepted_stamp_.isZero() && stamp >= last_accepted_stamp_ &&
      (stamp - last_accepted_stamp_).toSec() < 0.95 * period)
    return false;
  last_accepted_stamp_ = stamp;
  return true;
}

void RelocalizerNodelet::trackingLostCallback(const std_msgs::BoolConstPtr& msg) {
  try {
    if (!msg->data) return;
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
    NODELET_INFO("tracking lost: relocalizing the %s frame",
                 latest && isFresh(*latest) && !processed ? "last" : "next");
    if (latest && isFresh(*latest) && !processed) {
      slot_.submit(*latest);
    } else {
      slot_.requestNext();
    }
  } catch (const std::exception& e) {
    NODELET_WARN_THROTTLE(5.0, "tracking_lost callback: %s", e.what());
  }
}

bool RelocalizerNodelet::isFresh(const Slot::Entry& entry) const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - entry.received).count() <=
         options_.max_frame_age;
}

bool RelocalizerNodelet::relocalizeService(btrf_relocalization::Relocalize::Request& req,
                                           btrf_relocalization::Relocalize::Response& res) {
  res.success = false;
  res.pose.header.frame_id = options_.map_frame;
  try {
    if (!hasModel()) {
      std::lock_guard<std::mutex> lock(model_mutex_);
      res.message = "no model loaded: " + model_status_;
      return true;
    }
    const double timeout = req.timeout_s > 0.0 ? req.timeout_s : options_.relocalize_timeout;
    std::optional<Slot::Entry> entry = slot_.latest();
    if (!entry || !isFresh(*entry))
      entry = slot_.waitNewer(entry ? entry->seq : 0, std::chrono::duration<double>(timeout));
    if (!entry) {
      res.message = "no synchronized frame within " + seconds(timeout) + " s: " + inputDiagnosis();
      return true;
    }
    const Outcome outcome = process(*entry);
    res.success = outcome.result.success;
    res.inliers = outcome.result.inliers;
    if (res.success) {
      res.pose = outcome.pose;
      std::ostringstream s;
      s << "relocalized the frame of " << outcome.result.header.stamp << ": " << outcome.result.inliers << " inliers ("
        << std::fixed << std::setprecision(1) << 100.0 * outcome.result.inlier_ratio << " %), "
        << outcome.result.total_ms << " ms";
      res.message = s.str();
    } else {
      res.message = outcome.result.failure_reason;
    }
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
    res.success = loadModel(req.path, &res.message);
  } catch (const std::exception& e) {
    res.success = false;
    res.message = e.what();
  }
  if (res.success) {
    NODELET_INFO("~load_model: %s", res.message.c_str());
  } else {
    NODELET_WARN("~load_model: %s", res.message.c_str());
  }
  return true;
}

bool RelocalizerNodelet::loadModel(const std::string& path, std::string* message) {
  std::lock_guard<std::mutex> changing(options_change_mutex_);  // not while dynamic_reconfigure swaps options
  const auto t0 = std::chrono::steady_clock::now();
  std::shared_ptr<const Forest> forest;  // one of the two, by the file's magic
  std::shared_ptr<const RgbForest> rgb_forest;
  std::shared_ptr<const Relocalizer> relocalizer;
  std::shared_ptr<const RgbRelocalizer> rgb;
  try {
    if (isRgbModelFile(path))
      rgb_forest = std::make_shared<const RgbForest>(loadRgbForest(path));
    else
      forest = std::make_shared<const Forest>(loadForest(path));
    RelocalizerOptions core;
    {
      std::lock_guard<std::mutex> lock(model_mutex_);
      core = core_options_;
    }
    makeRelocalizers(forest, rgb_forest, core, &relocalizer, &rgb);
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(model_mutex_);
    *message = "cannot load model '" + path + "': " + e.what() +
               ((relocalizer_ || rgb_relocalizer_) ? "; still using " + model_path_ : std::string("; no model loaded"));
    return false;
  }
  {
    std::lock_guard<std::mutex> lock(model_mutex_);
    relocalizer_ = relocalizer;
    forest_ = forest;
    rgb_relocalizer_ = rgb;
    rgb_forest_ = rgb_forest;
    model_path_ = path;
    model_status_ = (rgb_forest ? "RGB model " : "model ") + path + " loaded";
  }
  camera_checked_ = false;
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    last_outcome_.reset();  // a frame relocalized with the old model is no answer for the new one
  }
  const CameraModel& camera = rgb_forest ? rgb_forest->camera() : forest->camera();
  std::ostringstream s;
  if (rgb_forest)
    s << "loaded RGB model " << path << ": " << rgb_forest->numTrees() << " trees, " << rgb_forest->dims()
      << "-d SIFT descriptors, trained with fx " << camera.fx << " at " << camera.width << "x" << camera.height
      << (depth_subscribed_ ? " (depth is subscribed to but not used)" : "");
  else
    s << "loaded model " << path << ": " << forest->numTrees() << " trees, trained with fx " << camera.fx << " at "
      << camera.width << "x" << camera.height;
  s << " (" << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s)";
  *message = s.str();
  return true;
}

void RelocalizerNodelet::makeRelocalizers(const std::shared_ptr<const Forest>& forest,
                                          const std::shared_ptr<const RgbForest>& rgb_forest,
                                          const RelocalizerOptions& core,
                                          std::shared_ptr<const Relocalizer>* relocalizer,
                                          std::shared_ptr<const RgbRelocalizer>* rgb) const {
  relocalizer->reset();
  rgb->reset();
  if (forest) *relocalizer = std::make_shared<const Relocalizer>(forest, core);
  if (rgb_forest) *rgb = std::make_shared<const RgbRelocalizer>(rgb_forest, rgbOptions(core));
}

void RelocalizerNodelet::startReconfigure() {
  btrf_relocalization::RelocalizerConfig current;
  {
    std::lock_guard<std::mutex> lock(rate_mutex_);
    std::lock_guard<std::mutex> model_lock(model_mutex_);
    current = toConfig(options_, core_options_);
  }
  reconfigure_server_ = std::make_unique<dynamic_reconfigure::Server<btrf_relocalization::RelocalizerConfig>>(
      reconfigure_mutex_, getPrivateNodeHandle());
  // The server starts from the cfg's defaults overridden by the parameter server (and clamped to the cfg's
  // ranges): give it the values in use first, so that the first callback changes nothing.
  reconfigure_server_->updateConfig(current);
  reconfigure_server_->setCallback(
      boost::bind(&RelocalizerNodelet::reconfigureCallback, this, boost::placeholders::_1, boost::placeholders::_2));
}

void RelocalizerNodelet::reconfigureCallback(btrf_relocalization::RelocalizerConfig& config, uint32_t) {
  try {
    std::lock_guard<std::mutex> changing(options_change_mutex_);  // not while ~load_model swaps the model
    NodeOptions node;
    {
      std::lock_guard<std::mutex> lock(rate_mutex_);
      node = options_;
    }
    RelocalizerOptions core;
    std::shared_ptr<const Relocalizer> old;
    std::shared_ptr<const Forest> forest;
    std::shared_ptr<const RgbRelocalizer> old_rgb;
    std::shared_ptr<const RgbForest> rgb_forest;
    {
      std::lock_guard<std::mutex> lock(model_mutex_);
      core = core_options_;
      old = relocalizer_;
      forest = forest_;
      old_rgb = rgb_relocalizer_;
      rgb_forest = rgb_forest_;
    }
    const btrf_relocalization::RelocalizerConfig before = toConfig(node, core);
    try {
      applyConfig(config, &node, &core);
    } catch (const std::exception& e) {
      NODELET_WARN("dynamic_reconfigure: rejected (%s); keeping the current values", e.what());
      config = before;  // the server reports (and stores) what is in use
      return;
    }
    if (sameKnobs(toConfig(node, core), before)) return;
    // The model's relocalizer holds its options: a new one on the same forest (shared, not copied) is swapped
    // in as ~load_model does; a frame being processed finishes with the old one.
    std::shared_ptr<const Relocalizer> next;
    std::shared_ptr<const RgbRelocalizer> next_rgb;
    makeRelocalizers(old ? forest : nullptr, old_rgb ? rgb_forest : nullptr, core, &next, &next_rgb);
    {
      std::lock_guard<std::mutex> lock(rate_mutex_);
      options_.max_rate_hz = node.max_rate_hz;
    }
    {
      std::lock_guard<std::mutex> lock(model_mutex_);
      core_options_ = core;
      if (old) relocalizer_ = next;
      if (old_rgb) rgb_relocalizer_ = next_rgb;
    }
    {
      std::lock_guard<std::mutex> lock(cache_mutex_);
      last_outcome_.reset();  // a frame relocalized with the old knobs is no answer for the new ones
    }
    NODELET_INFO(
        "dynamic_reconfigure: max_leaves %d, max_margin %g, descriptor_dc_weight %g, num_hypotheses %d, batch_size %d, "
        "refine_iterations %d, inlier_threshold_m %g, rigidity_tolerance_m %g, min_inliers %d, "
        "min_inlier_ratio %g, max_rate_hz %g (from the next frame)",
        config.max_leaves, config.max_margin, config.descriptor_dc_weight, config.num_hypotheses, config.batch_size,
        config.refine_iterations, config.inlier_threshold_m, config.rigidity_tolerance_m, config.min_inliers,
        config.min_inlier_ratio, config.max_rate_hz);
  } catch (const std::exception& e) {
    NODELET_WARN("dynamic_reconfigure: %s", e.what());
  }
}

std::shared_ptr<const Relocalizer> RelocalizerNodelet::relocalizer() const {
  std::lock_guard<std::mutex> lock(model_mutex_);
  return relocalizer_;
}

std::shared_ptr<const RgbRelocalizer> RelocalizerNodelet::rgbRelocalizer() const {
  std::lock_guard<std::mutex> lock(model_mutex_);
  return rgb_relocalizer_;
}

RgbRelocalizerOptions RelocalizerNodelet::rgbOptions(const RelocalizerOptions& core) const {
  RgbRelocalizerOptions o;
  o.prediction.max_leaves = core.prediction.max_leaves;
  o.min_inliers = std::max(4, core.min_inliers);
  o.min_inlier_ratio = core.min_inlier_ratio;
  o.ransac.seed = core.ransac.seed;
  o.threads = core.threads;
  o.pnp.reprojection_threshold_px = options_.reprojection_threshold_px;
  o.validate();
  return o;
}

std::string RelocalizerNodelet::inputDiagnosis() const {
  const double now = steadySeconds();
  const auto seen = [now](const std::atomic<double>& t) { return t.load() > 0.0 && now - t.load() < 2.0; };
  if (!seen(last_color_s_)) return "no colour image on " + color_sub_.getTopic() + " in the last 2 s";
  if (depth_subscribed_ && !seen(last_depth_s_))
    return "colour images arrive on " + color_sub_.getTopic() + " but no depth image on " + depth_sub_.getTopic() +
           ": the RGB-D model needs depth (registered to the colour camera)";
  if (!seen(last_info_s_)) return "no camera_info on " + info_sub_.getTopic() + " in the last 2 s";
  if (!seen(last_sync_s_))
    return std::string("colour, depth and camera_info arrive but never synchronize (") +
           (options_.exact_sync ? "exact_sync: stamps must be equal" : "their stamps are too far apart") + ")";
  return "frames arrive";
}

void RelocalizerNodelet::watchdogCallback(const ::ros::WallTimerEvent&) {
  try {
    const double now = steadySeconds();
    if (now - start_s_ < 3.0 || now - last_sync_s_.load() < 3.0 || last_color_s_.load() == 0.0) return;
    const std::string diagnosis = inputDiagnosis();
    const bool no_depth = depth_subscribed_ && now - last_color_s_.load() < 2.0 && now - last_depth_s_.load() >= 2.0;
    if (no_depth && !depth_missing_reported_) {
      depth_missing_reported_ = true;
      NODELET_ERROR("%s. No pose until depth arrives (or use an RGB model: btrf_train --mode rgb, ~use_depth false).",
                    diagnosis.c_str());
    } else if (!no_depth) {
      NODELET_WARN_THROTTLE(30.0, "no synchronized frame: %s", diagnosis.c_str());
    }
  } catch (const std::exception& e) {
    NODELET_WARN_THROTTLE(30.0, "watchdog: %s", e.what());
  }
}

void RelocalizerNodelet::diagnose(diagnostic_updater::DiagnosticStatusWrapper& status) {
  using diagnostic_msgs::DiagnosticStatus;
  const ProcessingStatistics::Summary s = statistics_.summary();
  bool loaded = false;
  std::string model;
  {
    std::lock_guard<std::mutex> lock(model_mutex_);
    loaded = relocalizer_ != nullptr || rgb_relocalizer_ != nullptr;
    model = loaded ? model_path_ : model_status_;
  }
  const std::string input = inputDiagnosis();
  status.add("model loaded", loaded);
  status.add("model", model);
  status.add("mode", modeName(options_.mode));
  status.add("input", input);
  status.add("frames processed in window", s.frames);
  status.addf("processing rate (Hz)", "%.2f", s.rate_hz);
  status.addf("latency median (ms)", "%.1f", s.latency_ms_median);
  status.addf("latency max (ms)", "%.1f", s.latency_ms_max);
  status.addf("processing median (ms)", "%.1f", s.processing_ms_median);
  status.addf("success ratio", "%.2f", s.success_ratio);
  status.add("frames dropped", slot_.dropped());
  if (!loaded) {
    status.summary(DiagnosticStatus::ERROR, "no model loaded");
  } else if (options_.mode == Mode::kContinuous && s.frames == 0) {
    status.summary(DiagnosticStatus::WARN, "no frame processed: " + input);
  } else if (s.frames > 0 && s.success_ratio < 0.5) {
    status.summary(DiagnosticStatus::WARN, "most frames give no pose");
  } else {
    status.summary(DiagnosticStatus::OK, options_.mode == Mode::kContinuous ? "relocalizing" : "waiting for a trigger");
  }
}

}  // namespace ros
}  // namespace btrf

PLUGINLIB_EXPORT_CLASS(btrf::ros::RelocalizerNodelet, nodelet::Nodelet)
