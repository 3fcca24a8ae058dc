#pragma once
// The nodelet's outputs: turns a core result into ~result (always), ~pose and ~inliers (on success) and tf
// (map -> odom through odometry at the image stamp, or map -> camera / base_frame), with the base_frame
// lookup, the odometry-gap check and the one-parent-per-frame check; re-sends the last map -> odom from a thread
// of its own.
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <ros/ros.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>

#include <btrf_relocalization/RelocalizationResult.h>

#include "btrf/map/map_cloud.h"
#include "btrf/pipeline/odometry_gate.h"
#include "btrf/pipeline/result.h"
#include "btrf/ros/node_options.h"
#include "btrf/ros/sampled_tf_listener.h"

namespace btrf {
namespace ros {

// What one frame gave, as published (and cached for the service).
struct Outcome {
  uint64_t seq = 0;
  btrf_relocalization::RelocalizationResult result;
  geometry_msgs::PoseWithCovarianceStamped pose;  // valid when result.success
  std::string camera_frame;                       // the colour image's frame_id
  Pose map_from_camera = Pose::Identity();
  Pose map_from_child = Pose::Identity();                  // child: base_frame when set, else the camera
  Covariance6d map_covariance = Covariance6d::Identity();  // world side, in map_frame (pose_uncertainty.h)
  std::vector<Eigen::Vector3f> inlier_points;              // map frame; filled only while ~inliers has subscribers
};

class PosePublisher {
 public:
  // Advertises ~pose, ~result and ~inliers on pnh; listens to tf on nh; starts the re-send thread.
  PosePublisher(::ros::NodeHandle& nh, ::ros::NodeHandle& pnh, const NodeOptions& options);
  ~PosePublisher();  // stops the re-send thread
  PosePublisher(const PosePublisher&) = delete;
  PosePublisher& operator=(const PosePublisher&) = delete;

  // An outcome for a frame stamped `stamp` from `camera_frame` that gave no result (failure_reason).
  Outcome failed(uint64_t seq, const ::ros::Time& stamp, const std::string& camera_frame,
                 const std::string& failure_reason) const;
  // The result's fields, the pose of the child frame (camera, or base_frame through tf) with its covariance.
  void fill(RelocalizationResult r, Outcome* out) const;
  // Publishes ~result, and on success ~pose, ~inliers and tf. frames_dropped goes into ~result. In continuous mode
  // with odom_frame a pose the odometry gate rejects (gate()) is a failure with the reason: ~result only.
  void publish(Outcome* outcome, uint64_t frames_dropped);
  // Subscribers of ~pose, ~result and ~inliers together (lazy subscription in continuous mode).
  uint32_t outputSubscribers() const {
    return pose_pub_.getNumSubscribers() + result_pub_.getNumSubscribers() + inliers_pub_.getNumSubscribers();
  }
  // The prior of initialpose (as amcl's: geometry_msgs/PoseWithCovarianceStamped in map_frame, of base_frame when
  // set, else of the camera) for the next relocalization, in the model's frame; consumed. Empty when none came, or
  // (with the reason in *why) when base_frame -> camera_frame is not in tf at the stamp.
  std::optional<PosePrior> takePrior(const std::string& camera_frame, const ::ros::Time& stamp, std::string* why);
  // ~map_cloud (latched): the map beside the model file (btrf::mapPathFor), in map_frame (map_from_model
  // applied), or an empty cloud when the model has none. Returns a line for the log. Never throws.
  std::string publishMap(const std::string& model_path);
  // The same for a map in memory (live learning's), in the model's frame; `what` names it in the line.
  std::string publishMap(const MapCloud& cloud, const std::string& what);
  // Live learning: the SLAM pose map_frame <- camera_frame at `stamp` through tf (any chain), waiting up to
  // tf_lookup_timeout. Empty, with the reason in *why, when tf has none, when its newest is more than max_gap
  // older than the stamp (stale: no wait), when it interpolates across samples further apart than max_gap, or
  // when the chain goes through a transform this node published (its own relocalized poses are no SLAM pose).
  std::optional<Pose> slamPose(const std::string& camera_frame, const ::ros::Time& stamp, double max_gap,
                               std::string* why) const;

 private:
  void send(MapCloud* cloud);  // ~map_cloud: the cloud (width, height set here) in map_frame, stamped now
  // odom_frame <- camera at the image stamp, or nothing (with a warning) when tf has none.
  std::optional<Pose> odomFromCamera(const Outcome& outcome) const;
  void sendMapToOdom(const Outcome& outcome, const Pose& odom_from_camera);
  // The odometry gate (gate_mahalanobis, confirm_frames): "" when the pose may move map -> odom, else why not.
  std::string gate(const Outcome& outcome, const Pose& odom_from_camera);
  void sendMapToChild(const Outcome& outcome);
  bool parentIsFree(const std::string& child, std::string* parent) const;
  // target <- source at the image stamp (waiting up to tf_lookup_timeout). Throws tf2::TransformException, also
  // when the lookup interpolated across samples further apart than max_odom_gap (odometry dropped out or late).
  geometry_msgs::TransformStamped lookupAtStamp(const std::string& target, const std::string& source,
                                                const ::ros::Time& stamp) const;
  // The re-send thread: every tf_rate_hz of ROS time (simulated too), checked 4 times as often on the steady clock,
  // the last map -> odom stamped now + transform_tolerance. Not a roscpp timer: on Debian 11 (roscpp 1.15.9) a
  // ros::Timer, and a ros::SteadyTimer as well, of the nodelet sometimes never fired, in about half the runs of the
  // slam_drift rostest under load, while its other callbacks ran.
  void resendLoop();
  void resend(const ::ros::Time& now);
  // initialpose: kept for the next relocalization; the odometry gate starts afresh.
  void onInitialPose(const geometry_msgs::PoseWithCovarianceStamped::ConstPtr& msg);

  const NodeOptions options_;
  const Pose map_from_model_;  // options_.map_from_model
  const bool model_is_map_;    // map_from_model_ is the identity
  ::ros::Publisher pose_pub_, result_pub_, inliers_pub_, map_pub_;
  std::unique_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<SampledTfListener> tf_listener_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  mutable std::mutex tf_mutex_;
  std::optional<geometry_msgs::TransformStamped> map_from_odom_;  // last map -> odom, re-sent by resendLoop
  ::ros::Time last_tf_stamp_;
  std::string own_child_;  // the child of the last map_frame -> X this node sent (under tf_mutex_)
  // slamPose: the newest SLAM transform's stamp when a lookup last waited in vain for a later one. Until a newer
  // transform arrives, the next lookups do not wait again (tracking is lost: every frame of the stretch would
  // wait tf_lookup_timeout and frames would be dropped). Under tf_mutex_.
  mutable ::ros::Time slam_waited_on_;
  // The odometry gate (pipeline/odometry_gate.h), under tf_mutex_; none when gate_mahalanobis is 0.
  std::optional<OdometryGate> gate_;
  std::optional<geometry_msgs::PoseWithCovarianceStamped> prior_msg_;  // initialpose, under tf_mutex_
  ::ros::Subscriber prior_sub_;
  std::mutex resend_mutex_;
  std::condition_variable resend_wake_;
  bool resend_stop_ = false;  // under resend_mutex_
  std::thread resend_thread_;  // last: started when everything it reads exists
};

}  // namespace ros
}  // namespace btrf
