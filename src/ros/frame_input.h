#pragma once
// The nodelet's input: colour + camera_info (+ depth, unless the RGB-only pipeline runs) through image_transport
// and message_filters (ExactTime or ApproximateTime), arrival times per topic, a watchdog that says which input
// is missing, the tracking_lost trigger, and the max_rate_hz limiter. The camera topics can be subscribed to and
// unsubscribed from at run time (lazy subscription, docs/ros.md); tracking_lost stays subscribed.
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include <image_transport/image_transport.h>
#include <image_transport/subscriber_filter.h>
#include <message_filters/subscriber.h>
#include <message_filters/sync_policies/approximate_time.h>
#include <message_filters/sync_policies/exact_time.h>
#include <message_filters/synchronizer.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Bool.h>

#include "btrf/ros/node_options.h"

namespace btrf {
namespace ros {

// Seconds on the steady clock (arrival times, lingering): never jumps with the wall or ROS clock.
double steadySeconds();

struct InputFrame {  // one synchronized input, shared with the messages (no copy)
  sensor_msgs::ImageConstPtr color;
  sensor_msgs::CameraInfoConstPtr info;
  sensor_msgs::ImageConstPtr depth;  // null when depth is not subscribed (RGB-only pipeline)
  bool relocalize = true;            // live learning: relocalize it when it has no SLAM pose (mode, max_rate_hz)
};

// At most max_rate_hz frames per second by image stamp (0: no limit); the rate can change at run time.
class RateLimiter {
 public:
  explicit RateLimiter(double max_rate_hz) : max_rate_hz_(max_rate_hz) {}
  void setRate(double max_rate_hz);
  bool allows(const ::ros::Time& stamp);

 private:
  std::mutex mutex_;
  double max_rate_hz_;
  ::ros::Time last_accepted_;
};

class FrameInput {
 public:
  using FrameCallback = std::function<void(const InputFrame&)>;
  using TriggerCallback = std::function<void(bool)>;  // the tracking_lost value
  // Subscribes rgb/image, rgb/camera_info (and depth/image when subscribe_depth) on nh, with transport hints
  // from pnh (now, or from the first setSubscribed(true) when subscribe_now is false), and tracking_lost; on_frame
  // receives each synchronized frame, on_lost each tracking_lost (true or false).
  FrameInput(::ros::NodeHandle& nh, ::ros::NodeHandle& pnh, const NodeOptions& options, bool subscribe_depth,
             bool subscribe_now, FrameCallback on_frame, TriggerCallback on_lost);
  FrameInput(const FrameInput&) = delete;
  FrameInput& operator=(const FrameInput&) = delete;

  bool depthSubscribed() const { return depth_subscribed_; }
  // Subscribes to the camera topics (with a fresh synchronizer: nothing of an earlier subscription pairs with
  // the new messages) or unsubscribes from them. Unsubscribing waits for the subscriber callbacks in progress:
  // never call it from on_frame. Thread-safe.
  void setSubscribed(bool on);
  bool subscribed() const { return subscribed_; }
  // The colour topic carries rectified images (its name starts with image_rect): camera_info's P applies.
  bool colorRectified() const;
  // What the input looks like: "frames arrive", or which topic is missing / why nothing synchronizes.
  std::string diagnosis() const;
  std::string describe() const;  // "colour T, depth T, camera_info T, approximate sync"
  // The checks of a frame about to be relocalized, each logged once: the camera_info against the frame's camera and
  // the model's (cameraNotes; again after resetCameraCheck(), for a new model), and depth whose frame_id differs
  // from the colour's (once per pair: likely unregistered). Called by one thread at a time.
  void checkOnce(const InputFrame& in, const CameraModel& frame_camera, const CameraModel& model_camera);
  void resetCameraCheck() { camera_checked_ = false; }

 private:
  using ApproxPolicy =
      message_filters::sync_policies::ApproximateTime<sensor_msgs::Image, sensor_msgs::CameraInfo, sensor_msgs::Image>;
  using ExactPolicy =
      message_filters::sync_policies::ExactTime<sensor_msgs::Image, sensor_msgs::CameraInfo, sensor_msgs::Image>;
  using ApproxPolicyRgb = message_filters::sync_policies::ApproximateTime<sensor_msgs::Image, sensor_msgs::CameraInfo>;
  using ExactPolicyRgb = message_filters::sync_policies::ExactTime<sensor_msgs::Image, sensor_msgs::CameraInfo>;

  void synchronize(uint32_t queue);
  void onFrame(const sensor_msgs::ImageConstPtr& color, const sensor_msgs::CameraInfoConstPtr& info,
               const sensor_msgs::ImageConstPtr& depth);
  void onColorFrame(const sensor_msgs::ImageConstPtr& color, const sensor_msgs::CameraInfoConstPtr& info);
  void onTrackingLost(const std_msgs::BoolConstPtr& msg);
  void watchdog(const ::ros::WallTimerEvent& event);

  const NodeOptions options_;
  const bool depth_subscribed_;
  ::ros::NodeHandle nh_, pnh_;  // the topics' namespace; the transport hints' parameters
  const std::string color_topic_, depth_topic_, info_topic_;  // resolved names
  std::mutex subscribe_mutex_;  // setSubscribed
  std::atomic<bool> subscribed_{false};
  FrameCallback on_frame_;
  TriggerCallback on_lost_;
  // Steady seconds of the last message on each topic (0: never).
  std::atomic<double> last_color_s_{0.0}, last_depth_s_{0.0}, last_info_s_{0.0}, last_sync_s_{0.0};
  std::atomic<double> start_s_{0.0};  // the last subscription's start
  bool depth_missing_reported_ = false;
  std::atomic<bool> camera_checked_{false};
  std::string unregistered_warned_;  // the frame-id pair warned about

  image_transport::ImageTransport image_transport_;
  image_transport::SubscriberFilter color_sub_, depth_sub_;
  message_filters::Subscriber<sensor_msgs::CameraInfo> info_sub_;
  std::unique_ptr<message_filters::Synchronizer<ApproxPolicy>> approx_sync_;
  std::unique_ptr<message_filters::Synchronizer<ExactPolicy>> exact_sync_;
  std::unique_ptr<message_filters::Synchronizer<ApproxPolicyRgb>> approx_sync_rgb_;
  std::unique_ptr<message_filters::Synchronizer<ExactPolicyRgb>> exact_sync_rgb_;
  ::ros::Subscriber tracking_lost_sub_;
  ::ros::WallTimer watchdog_timer_;
};

}  // namespace ros
}  // namespace btrf
