#pragma once
// btrf_relocalization/RelocalizerNodelet: the ROS wrapper of btrf::Relocalizer (or, with an RGB model, of
// btrf::RgbRelocalizer, then without depth). Subscribes to colour,
// camera_info and depth, relocalizes the latest synchronized frame in a worker thread, and publishes the
// pose, a result message and tf (map -> odom, or map -> camera without odometry). See README, "ROS".
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <diagnostic_updater/diagnostic_updater.h>
#include <dynamic_reconfigure/server.h>
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <image_transport/image_transport.h>
#include <image_transport/subscriber_filter.h>
#include <message_filters/subscriber.h>
#include <message_filters/sync_policies/approximate_time.h>
#include <message_filters/sync_policies/exact_time.h>
#include <message_filters/synchronizer.h>
#include <nodelet/nodelet.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Bool.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>
#include <boost/thread/recursive_mutex.hpp>

#include <btrf_relocalization/LoadModel.h>
#include <btrf_relocalization/RelocalizationResult.h>
#include <btrf_relocalization/Relocalize.h>
#include <btrf_relocalization/RelocalizerConfig.h>

#include "btrf/relocalizer.h"
#include "btrf/rgb/rgb_relocalizer.h"
#include "btrf/ros/latest_frame_slot.h"
#include "btrf/ros/node_options.h"
#include "btrf/ros/sampled_tf_listener.h"
#include "btrf/ros/statistics.h"

namespace btrf {
namespace ros {

class RelocalizerNodelet : public nodelet::Nodelet {
 public:
  RelocalizerNodelet() = default;
  ~RelocalizerNodelet() override;

 private:
  struct Frame {  // one synchronized input, shared with the messages (no copy)
    sensor_msgs::ImageConstPtr color;
    sensor_msgs::CameraInfoConstPtr info;
    sensor_msgs::ImageConstPtr depth;  // null when depth is not subscribed (RGB-only pipeline)
  };
  using Slot = LatestFrameSlot<Frame>;
  struct Outcome {
    uint64_t seq = 0;
    btrf_relocalization::RelocalizationResult result;
    geometry_msgs::PoseWithCovarianceStamped pose;  // valid when result.success
    std::string camera_frame;                       // the colour image's frame_id
    Pose map_from_camera = Pose::Identity();
    Pose map_from_child = Pose::Identity();      // child: base_frame when set, else the camera
    std::vector<Eigen::Vector3f> inlier_points;  // map frame; filled only while ~inliers has subscribers
  };
  using ApproxPolicy =
      message_filters::sync_policies::ApproximateTime<sensor_msgs::Image, sensor_msgs::CameraInfo, sensor_msgs::Image>;
  using ExactPolicy =
      message_filters::sync_policies::ExactTime<sensor_msgs::Image, sensor_msgs::CameraInfo, sensor_msgs::Image>;
  // Without depth (RGB-only pipeline): colour and camera_info.
  using ApproxPolicyRgb = message_filters::sync_policies::ApproximateTime<sensor_msgs::Image, sensor_msgs::CameraInfo>;
  using ExactPolicyRgb = message_filters::sync_policies::ExactTime<sensor_msgs::Image, sensor_msgs::CameraInfo>;

  void onInit() override;
  void subscribe();
  void advertise();

  // Inputs (callbacks catch everything).
  void frameCallback(const sensor_msgs::ImageConstPtr& color, const sensor_msgs::CameraInfoConstPtr& info,
                     const sensor_msgs::ImageConstPtr& depth);
  // Colour and camera_info only (depth not subscribed): frameCallback without depth.
  void colorFrameCallback(const sensor_msgs::ImageConstPtr& color, const sensor_msgs::CameraInfoConstPtr& info);
  void trackingLostCallback(const std_msgs::BoolConstPtr& msg);
  bool relocalizeService(btrf_relocalization::Relocalize::Request& req, btrf_relocalization::Relocalize::Response& res);
  bool loadModelService(btrf_relocalization::LoadModel::Request& req, btrf_relocalization::LoadModel::Response& res);
  void tfTimerCallback(const ::ros::TimerEvent& event);
  void watchdogCallback(const ::ros::WallTimerEvent& event);
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& status);
  // dynamic_reconfigure: validates the new knobs and swaps them in for the next frame (or keeps the old ones).
  void startReconfigure();
  void reconfigureCallback(btrf_relocalization::RelocalizerConfig& config, uint32_t level);

  // Processing: one frame at a time (worker and service share it); publishes and caches the outcome.
  void workerLoop();
  Outcome process(const Slot::Entry& entry);
  // relocalize: the RGB-D or the RGB-only core; model_camera: the camera the model was trained with.
  Outcome relocalizeFrame(const Slot::Entry& entry,
                          const std::function<RelocalizationResult(const RgbdFrame&)>& relocalize,
                          const CameraModel& model_camera);
  void publishOutcome(Outcome* outcome);
  void updateTf(const Outcome& outcome);
  bool parentIsFree(const std::string& child, std::string* parent) const;
  // target <- source at the image stamp (waiting up to tf_lookup_timeout). Throws tf2::TransformException, also
  // when the lookup interpolated across samples further apart than max_odom_gap (odometry dropped out or late).
  geometry_msgs::TransformStamped lookupAtStamp(const std::string& target, const std::string& source,
                                                const ::ros::Time& stamp);
  void checkCameraOnce(const sensor_msgs::CameraInfo& info, const CameraModel& frame_camera,
                       const CameraModel& model_camera);

  bool loadModel(const std::string& path, std::string* message);
  std::shared_ptr<const Relocalizer> relocalizer() const;
  std::shared_ptr<const RgbRelocalizer> rgbRelocalizer() const;
  bool hasModel() const { return relocalizer() || rgbRelocalizer(); }
  // The RGB-only core's options from the node's and the shared core knobs (max_leaves, min_inliers, ...).
  // Relocalizers with the options `core` for whichever forest is given (shared, not copied); null otherwise.
  void makeRelocalizers(const std::shared_ptr<const Forest>& forest, const std::shared_ptr<const RgbForest>& rgb_forest,
                        const RelocalizerOptions& core, std::shared_ptr<const Relocalizer>* relocalizer,
                        std::shared_ptr<const RgbRelocalizer>* rgb) const;
  RgbRelocalizerOptions rgbOptions(const RelocalizerOptions& core) const;
  bool depthSubscribed() const { return depth_subscribed_; }
  bool rateAllows(const ::ros::Time& stamp);
  bool isFresh(const Slot::Entry& entry) const;
  std::string inputDiagnosis() const;

  NodeOptions options_;              // max_rate_hz changes at run time: read and written under rate_mutex_
  RelocalizerOptions core_options_;  // changes at run time: read and written under model_mutex_

  std::mutex options_change_mutex_;  // ~load_model and dynamic_reconfigure, one at a time
  mutable std::mutex model_mutex_;
  std::shared_ptr<const Relocalizer> relocalizer_;
  std::shared_ptr<const Forest> forest_;  // relocalizer_'s, for a new relocalizer on dynamic_reconfigure
  // An RGB model (btrf_train --mode rgb) instead: then relocalizer_ and forest_ are null, and the other way round.
  std::shared_ptr<const RgbRelocalizer> rgb_relocalizer_;
  std::shared_ptr<const RgbForest> rgb_forest_;
  bool depth_subscribed_ = true;  // set once in subscribe()
  std::string model_path_, model_status_;
  std::atomic<bool> camera_checked_{false};

  Slot slot_;
  std::mutex process_mutex_;  // one relocalization at a time
  std::mutex cache_mutex_;
  std::optional<Outcome> last_outcome_;
  std::thread worker_;
  ProcessingStatistics statistics_;

  std::mutex rate_mutex_;
  ::ros::Time last_accepted_stamp_;

  // Input monitoring (steady seconds of the last message on each topic, 0: never).
  std::atomic<double> last_color_s_{0.0}, last_depth_s_{0.0}, last_info_s_{0.0}, last_sync_s_{0.0};
  double start_s_ = 0.0;
  bool depth_missing_reported_ = false;

  std::unique_ptr<image_transport::ImageTransport> image_transport_;
  image_transport::SubscriberFilter color_sub_, depth_sub_;
  message_filters::Subscriber<sensor_msgs::CameraInfo> info_sub_;
  std::unique_ptr<message_filters::Synchronizer<ApproxPolicy>> approx_sync_;
  std::unique_ptr<message_filters::Synchronizer<ExactPolicy>> exact_sync_;
  std::unique_ptr<message_filters::Synchronizer<ApproxPolicyRgb>> approx_sync_rgb_;
  std::unique_ptr<message_filters::Synchronizer<ExactPolicyRgb>> exact_sync_rgb_;
  ::ros::Subscriber tracking_lost_sub_;
  ::ros::Publisher pose_pub_, result_pub_, inliers_pub_;
  // The services wait for frames: they run on a queue and thread of their own, so that a waiting call never
  // holds a thread that the image callbacks need.
  ::ros::CallbackQueue service_queue_;
  std::unique_ptr<::ros::AsyncSpinner> service_spinner_;
  ::ros::ServiceServer relocalize_srv_, load_model_srv_;

  std::unique_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<SampledTfListener> tf_listener_;
  std::unique_ptr<tf2_ros::TransformBroadcaster> tf_broadcaster_;
  std::mutex tf_mutex_;
  std::optional<geometry_msgs::TransformStamped> map_from_odom_;  // last map -> odom, re-sent by the timer
  ::ros::Time last_tf_stamp_;

  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;
  ::ros::Timer tf_timer_;  // ROS time: re-sent stamps advance with the (possibly simulated) clock
  ::ros::WallTimer watchdog_timer_, diagnostics_timer_;

  boost::recursive_mutex reconfigure_mutex_;  // the server's own
  std::unique_ptr<dynamic_reconfigure::Server<btrf_relocalization::RelocalizerConfig>> reconfigure_server_;
};

}  // namespace ros
}  // namespace btrf
