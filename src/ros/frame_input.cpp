#include "frame_input.h"

#include "btrf/ros/conversions.h"

#include <chrono>

namespace btrf {
namespace ros {

double steadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void RateLimiter::setRate(double max_rate_hz) {
  std::lock_guard<std::mutex> lock(mutex_);
  max_rate_hz_ = max_rate_hz;
}

bool RateLimiter::allows(const ::ros::Time& stamp) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (max_rate_hz_ <= 0.0) return true;
  const double period = 1.0 / max_rate_hz_;
  // 5 % slack for stamp jitter; a stamp going backwards (bag restarted) resets the limiter.
  if (!last_accepted_.isZero() && stamp >= last_accepted_ && (stamp - last_accepted_).toSec() < 0.95 * period)
    return false;
  last_accepted_ = stamp;
  return true;
}

FrameInput::FrameInput(::ros::NodeHandle& nh, ::ros::NodeHandle& pnh, const NodeOptions& options,
                       bool subscribe_depth, bool subscribe_now, FrameCallback on_frame, TriggerCallback on_lost)
    : options_(options),
      depth_subscribed_(subscribe_depth),
      nh_(nh),
      pnh_(pnh),
      color_topic_(nh.resolveName("rgb/image")),
      depth_topic_(nh.resolveName("depth/image")),
      info_topic_(nh.resolveName("rgb/camera_info")),
      on_frame_(std::move(on_frame)),
      on_lost_(std::move(on_lost)),
      start_s_(steadySeconds()),
      image_transport_(nh) {
  // Arrival times per topic, to say which input is missing when frames do not synchronize (the filters keep
  // these callbacks across subscriptions).
  color_sub_.registerCallback(boost::function<void(const sensor_msgs::ImageConstPtr&)>(
      [this](const sensor_msgs::ImageConstPtr&) { last_color_s_ = steadySeconds(); }));
  depth_sub_.registerCallback(boost::function<void(const sensor_msgs::ImageConstPtr&)>(
      [this](const sensor_msgs::ImageConstPtr&) { last_depth_s_ = steadySeconds(); }));
  info_sub_.registerCallback(boost::function<void(const sensor_msgs::CameraInfoConstPtr&)>(
      [this](const sensor_msgs::CameraInfoConstPtr&) { last_info_s_ = steadySeconds(); }));
  if (subscribe_now) setSubscribed(true);
  tracking_lost_sub_ = nh.subscribe("tracking_lost", 1, &FrameInput::onTrackingLost, this);
  watchdog_timer_ = nh.createWallTimer(::ros::WallDuration(1.0), &FrameInput::watchdog, this);
}

void FrameInput::setSubscribed(bool on) {
  std::lock_guard<std::mutex> lock(subscribe_mutex_);
  if (on == subscribed_) return;
  if (!on) {
    // shutdown() of each subscriber waits for its callback in progress: after these no callback of this
    // subscription runs, and the synchronizer can be replaced at the next subscription.
    color_sub_.unsubscribe();
    if (depth_subscribed_) depth_sub_.unsubscribe();
    info_sub_.unsubscribe();
    subscribed_ = false;
    return;
  }
  const uint32_t queue = static_cast<uint32_t>(options_.queue_size);
  synchronize(queue);  // a new synchronizer: no message of the last subscription waits in it
  start_s_ = steadySeconds();
  color_sub_.subscribe(image_transport_, "rgb/image", queue,
                       image_transport::TransportHints("raw", ::ros::TransportHints(), pnh_));
  if (depth_subscribed_)
    depth_sub_.subscribe(image_transport_, "depth/image", queue,
                         image_transport::TransportHints("raw", ::ros::TransportHints(), pnh_, "depth_image_transport"));
  info_sub_.subscribe(nh_, "rgb/camera_info", queue);
  subscribed_ = true;
}

void FrameInput::synchronize(uint32_t queue) {
  approx_sync_.reset();
  exact_sync_.reset();
  approx_sync_rgb_.reset();
  exact_sync_rgb_.reset();
  const bool limit = options_.max_sync_interval > 0.0;
  const ::ros::Duration interval(options_.max_sync_interval);
  if (!depth_subscribed_ && options_.exact_sync) {
    exact_sync_rgb_ =
        std::make_unique<message_filters::Synchronizer<ExactPolicyRgb>>(ExactPolicyRgb(queue), color_sub_, info_sub_);
    exact_sync_rgb_->registerCallback(&FrameInput::onColorFrame, this);
  } else if (!depth_subscribed_) {
    approx_sync_rgb_ = std::make_unique<message_filters::Synchronizer<ApproxPolicyRgb>>(ApproxPolicyRgb(queue),
                                                                                        color_sub_, info_sub_);
    if (limit) approx_sync_rgb_->setMaxIntervalDuration(interval);
    approx_sync_rgb_->registerCallback(&FrameInput::onColorFrame, this);
  } else if (options_.exact_sync) {
    exact_sync_ = std::make_unique<message_filters::Synchronizer<ExactPolicy>>(ExactPolicy(queue), color_sub_,
                                                                               info_sub_, depth_sub_);
    exact_sync_->registerCallback(&FrameInput::onFrame, this);
  } else {
    approx_sync_ = std::make_unique<message_filters::Synchronizer<ApproxPolicy>>(ApproxPolicy(queue), color_sub_,
                                                                                 info_sub_, depth_sub_);
    if (limit) approx_sync_->setMaxIntervalDuration(interval);
    approx_sync_->registerCallback(&FrameInput::onFrame, this);
  }
}

void FrameInput::onFrame(const sensor_msgs::ImageConstPtr& color, const sensor_msgs::CameraInfoConstPtr& info,
                         const sensor_msgs::ImageConstPtr& depth) {
  try {
    last_sync_s_ = steadySeconds();
    on_frame_(InputFrame{color, info, depth});
  } catch (const std::exception& e) {
    ROS_WARN_THROTTLE(5.0, "frame callback: %s", e.what());
  }
}

void FrameInput::onColorFrame(const sensor_msgs::ImageConstPtr& color, const sensor_msgs::CameraInfoConstPtr& info) {
  onFrame(color, info, sensor_msgs::ImageConstPtr());
}

void FrameInput::onTrackingLost(const std_msgs::BoolConstPtr& msg) {
  try {
    on_lost_(msg->data);
  } catch (const std::exception& e) {
    ROS_WARN_THROTTLE(5.0, "tracking_lost callback: %s", e.what());
  }
}

std::string FrameInput::diagnosis() const {
  if (!subscribed_)
    return "not subscribed to the cameras now (lazy_subscribe: only while a relocalization is pending or, in "
           "continuous mode, while tf is published or an output has a subscriber)";
  const double now = steadySeconds();
  const auto seen = [now](const std::atomic<double>& t) { return t.load() > 0.0 && now - t.load() < 2.0; };
  if (!seen(last_color_s_)) return "no colour image on " + color_topic_ + " in the last 2 s";
  if (depth_subscribed_ && !seen(last_depth_s_))
    return "colour images arrive on " + color_topic_ + " but no depth image on " + depth_topic_ +
           ": the RGB-D model needs depth (registered to the colour camera)";
  if (!seen(last_info_s_)) return "no camera_info on " + info_topic_ + " in the last 2 s";
  if (!seen(last_sync_s_))
    return std::string("colour, depth and camera_info arrive but never synchronize (") +
           (options_.exact_sync ? "exact_sync: stamps must be equal" : "their stamps are too far apart") + ")";
  return "frames arrive";
}

bool FrameInput::colorRectified() const { return isRectifiedTopic(color_topic_); }

std::string FrameInput::describe() const {
  return "colour " + color_topic_ + ", depth " +
         (depth_subscribed_ ? depth_topic_ : std::string("not subscribed (RGB only)")) + ", camera_info " +
         info_topic_ + (colorRectified() ? " (rectified colour: its P)" : " (its K)") + ", " +
         (options_.exact_sync ? "exact" : "approximate") + " sync";
}

void FrameInput::watchdog(const ::ros::WallTimerEvent&) {
  try {
    if (!subscribed_) return;  // lazy subscription: nothing is expected
    const double now = steadySeconds();
    if (now - start_s_ < 3.0 || now - last_sync_s_.load() < 3.0 || last_color_s_.load() == 0.0) return;
    const std::string why = diagnosis();
    const bool no_depth = depth_subscribed_ && now - last_color_s_.load() < 2.0 && now - last_depth_s_.load() >= 2.0;
    if (no_depth && !depth_missing_reported_) {
      depth_missing_reported_ = true;
      ROS_ERROR("%s. No pose until depth arrives (or use an RGB model: btrf_train --mode rgb, ~use_depth false).",
                why.c_str());
    } else if (!no_depth) {
      ROS_WARN_THROTTLE(30.0, "no synchronized frame: %s", why.c_str());
    }
  } catch (const std::exception& e) {
    ROS_WARN_THROTTLE(30.0, "watchdog: %s", e.what());
  }
}

void FrameInput::checkOnce(const InputFrame& in, const CameraModel& frame_camera, const CameraModel& model_camera) {
  if (!camera_checked_.exchange(true)) {
    const CameraNotes notes = cameraNotes(*in.info, frame_camera, model_camera);
    if (!notes.info.empty()) ROS_INFO("%s", notes.info.c_str());
    if (!notes.warning.empty()) ROS_WARN("%s", notes.warning.c_str());
  }
  if (!in.depth) return;
  const std::string& color_frame = in.color->header.frame_id;
  const std::string& depth_frame = in.depth->header.frame_id;
  if (depth_frame == color_frame) return;
  const std::string pair = color_frame + '\n' + depth_frame;
  if (pair == unregistered_warned_) return;  // once per pair of frame ids
  unregistered_warned_ = pair;
  ROS_WARN(
      "depth frame_id '%s' differs from the colour frame_id '%s': depth must be registered to the colour camera, "
      "pixel for pixel, or every 3-D point is wrong. Subscribe the driver's registered depth (openni2 / realsense: "
      "depth_registered/image_raw with depth registration on, azure_kinect_ros_driver: depth_to_rgb/image_raw); "
      "if this depth is registered already, the driver only names it differently and this warning can be ignored",
      depth_frame.c_str(), color_frame.c_str());
}

}  // namespace ros
}  // namespace btrf
