#include "pose_publisher.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include <nodelet/nodelet.h>
#include <sensor_msgs/PointCloud2.h>
#include <tf2/exceptions.h>

#include "btrf/ros/conversions.h"

namespace btrf {
namespace ros {

PosePublisher::PosePublisher(::ros::NodeHandle& nh, ::ros::NodeHandle& pnh, const NodeOptions& options)
    : options_(options),
      map_from_model_(options.mapFromModel()),
      model_is_map_(map_from_model_.matrix().isIdentity(0.0)),
      tf_buffer_(std::make_unique<tf2_ros::Buffer>()),
      tf_listener_(std::make_unique<SampledTfListener>(tf_buffer_.get(), nh)) {
  pose_pub_ = pnh.advertise<geometry_msgs::PoseWithCovarianceStamped>("pose", 10, /*latch=*/true);
  prior_sub_ = nh.subscribe("initialpose", 2, &PosePublisher::onInitialPose, this);
  result_pub_ = pnh.advertise<btrf_relocalization::RelocalizationResult>("result", 10);
  inliers_pub_ = pnh.advertise<sensor_msgs::PointCloud2>("inliers", 2);
  map_pub_ = pnh.advertise<sensor_msgs::PointCloud2>("map_cloud", 1, true);
  if (options_.gate_mahalanobis > 0.0) gate_.emplace(OdometryGateOptions{options_.gate_mahalanobis, options_.confirm_frames});
  if (options_.publish_tf && !options_.odom_frame.empty() && options_.tf_rate_hz > 0.0)
    resend_thread_ = std::thread([this] { resendLoop(); });
}

PosePublisher::~PosePublisher() {
  {
    std::lock_guard<std::mutex> lock(resend_mutex_);
    resend_stop_ = true;
  }
  resend_wake_.notify_all();
  if (resend_thread_.joinable()) resend_thread_.join();
}

Outcome PosePublisher::failed(uint64_t seq, const ::ros::Time& stamp, const std::string& camera_frame,
                              const std::string& failure_reason) const {
  Outcome out;
  out.seq = seq;
  out.camera_frame = camera_frame;
  out.result.header.stamp = stamp;
  out.result.header.frame_id = options_.map_frame;
  out.result.child_frame_id = options_.base_frame.empty() ? camera_frame : options_.base_frame;
  out.result.failure_reason = failure_reason;
  return out;
}

void PosePublisher::fill(RelocalizationResult r, Outcome* out) const {
  btrf_relocalization::RelocalizationResult& msg = out->result;
  msg.success = r.success;
  msg.failure_reason = r.failure_reason;
  msg.inliers = r.inliers;
  msg.inlier_ratio = r.inlier_ratio;
  msg.correspondences = r.correspondences;
  msg.mean_inlier_error_m = r.mean_inlier_error_m;
  msg.leaves_examined = r.leaves_examined;
  msg.prepare_ms = r.timings.prepare_ms;
  msg.descriptor_ms = r.timings.descriptor_ms;
  msg.forest_ms = r.timings.forest_ms;
  msg.ransac_ms = r.timings.ransac_ms;
  msg.refine_ms = r.timings.refine_ms;
  msg.keypoint_ms = r.timings.keypoint_ms;
  msg.from_keypoints = r.from_keypoints;
  msg.keypoint_matches = r.keypoint_matches;
  msg.map_ms = r.timings.map_ms;
  msg.map_points = r.map_points;
  msg.map_refined = r.map_refined;
  msg.map_residual_mm = r.map_residual_mm;
  msg.map_share = r.map_share;
  msg.model = r.model_name;
  msg.verify_ms = r.timings.verify_ms;
  msg.sift_ms = r.timings.sift_ms;
  msg.total_ms = r.timings.total_ms;
  if (r.inliers == 0) return;
  out->map_from_camera = map_from_model_ * r.world_from_camera;  // the model's world frame placed in the map
  out->map_from_child = out->map_from_camera;
  if (!options_.base_frame.empty()) {
    try {
      const geometry_msgs::TransformStamped camera_from_base =
          lookupAtStamp(out->camera_frame, options_.base_frame, msg.header.stamp);
      out->map_from_child = out->map_from_camera * transformFromMsg(camera_from_base.transform);
    } catch (const tf2::TransformException& e) {
      msg.success = false;
      msg.failure_reason = "no tf from " + out->camera_frame + " to base_frame " + options_.base_frame +
                           " at the image stamp: " + e.what();
      return;
    }
  }
  msg.pose.pose = poseToMsg(out->map_from_child);
  const Covariance6d world_side = model_is_map_ ? r.covariance : worldSideInParent(r.covariance, map_from_model_);
  out->map_covariance = world_side;
  covarianceToMsg(covarianceForPosition(world_side, out->map_from_child.translation()), &msg.pose.covariance);
  if (!msg.success) return;
  out->pose.header = msg.header;
  out->pose.pose = msg.pose;
  if (inliers_pub_.getNumSubscribers() > 0) {
    out->inlier_points = std::move(r.inlier_world_points);
    if (!model_is_map_)
      for (Eigen::Vector3f& x : out->inlier_points) x = (map_from_model_ * x.cast<double>()).cast<float>();
  }
}

void PosePublisher::publish(Outcome* outcome, uint64_t frames_dropped) {
  btrf_relocalization::RelocalizationResult& msg = outcome->result;
  msg.frames_dropped = static_cast<uint32_t>(frames_dropped);
  std::optional<Pose> odom_from_camera;
  if (msg.success && options_.publish_tf && !options_.odom_frame.empty()) {
    odom_from_camera = odomFromCamera(*outcome);
    if (odom_from_camera && options_.mode == Mode::kContinuous && options_.gate_mahalanobis > 0.0) {
      const std::string why = gate(*outcome, *odom_from_camera);
      if (!why.empty()) {
        msg.success = false;
        msg.failure_reason = why;
      }
    }
  }
  // tf first: whoever reacts to ~result or ~pose (a test, a SLAM stack asking tf for map -> odom at the stamp) finds
  // the transform of this frame sent already, not the previous one re-sent (resendLoop).
  if (msg.success && options_.publish_tf) {
    if (options_.odom_frame.empty())
      sendMapToChild(*outcome);
    else if (odom_from_camera)
      sendMapToOdom(*outcome, *odom_from_camera);
  }
  msg.latency_ms = (::ros::Time::now() - msg.header.stamp).toSec() * 1e3;
  result_pub_.publish(msg);
  if (!msg.success) {
    ROS_INFO_THROTTLE(5.0, "no pose for the frame of %.3f: %s", msg.header.stamp.toSec(), msg.failure_reason.c_str());
    return;
  }
  pose_pub_.publish(outcome->pose);
  if (!outcome->inlier_points.empty() && inliers_pub_.getNumSubscribers() > 0) {
    inliers_pub_.publish(pointsToCloud(outcome->inlier_points, msg.header));
    outcome->inlier_points.clear();  // not kept in the cache
  }
}

void PosePublisher::onInitialPose(const geometry_msgs::PoseWithCovarianceStamped::ConstPtr& msg) {
  if (!msg->header.frame_id.empty() && msg->header.frame_id != options_.map_frame) {
    ROS_WARN("initialpose ignored: its frame_id is %s, not map_frame %s", msg->header.frame_id.c_str(),
             options_.map_frame.c_str());
    return;
  }
  std::lock_guard<std::mutex> lock(tf_mutex_);
  prior_msg_ = *msg;
  if (gate_) gate_->reset();  // the user says where the robot is: the old map -> odom is no reference any more
  ROS_INFO("initialpose received: the next relocalization must agree with it");
}

std::optional<PosePrior> PosePublisher::takePrior(const std::string& camera_frame, const ::ros::Time& stamp,
                                                  std::string* why) {
  std::optional<geometry_msgs::PoseWithCovarianceStamped> msg;
  {
    std::lock_guard<std::mutex> lock(tf_mutex_);
    msg.swap(prior_msg_);
  }
  if (!msg) return std::nullopt;
  const Pose map_from_child = poseFromMsg(msg->pose.pose);
  Covariance6d position_side;
  for (int k = 0; k < 36; ++k) position_side(k / 6, k % 6) = msg->pose.covariance[k];
  // A zero (or negative) variance is an unknown one, as rviz's 2D Pose Estimate sends for z, roll and pitch.
  for (int i = 0; i < 6; ++i)
    if (!(position_side(i, i) > 0.0)) {
      position_side.row(i).setZero();
      position_side.col(i).setZero();
      position_side(i, i) = 1e6;
    }
  Pose map_from_camera = map_from_child;
  if (!options_.base_frame.empty()) {
    try {
      map_from_camera =
          map_from_child * transformFromMsg(lookupAtStamp(options_.base_frame, camera_frame, stamp).transform);
    } catch (const tf2::TransformException& e) {
      *why = "initialpose not used: no tf " + options_.base_frame + " -> " + camera_frame +
             " at the image stamp: " + e.what();
      return std::nullopt;
    }
  }
  // A world-side perturbation of the child's pose is one of the camera's too (the same rigid motion of the map).
  const Covariance6d world_side = worldSideFromPosition(position_side, map_from_child.translation());
  const Pose model_from_map = map_from_model_.inverse();
  PosePrior prior;
  prior.world_from_camera = model_from_map * map_from_camera;
  prior.covariance = model_is_map_ ? world_side : worldSideInParent(world_side, model_from_map);
  if (options_.gate_mahalanobis > 0.0) prior.gate = options_.gate_mahalanobis;
  return prior;
}

std::string PosePublisher::gate(const Outcome& outcome, const Pose& odom_from_camera) {
  OdometryGate::Verdict v;
  {
    std::lock_guard<std::mutex> lock(tf_mutex_);
    if (!gate_) return "";
    v = gate_->check(outcome.map_from_camera, outcome.map_covariance, odom_from_camera);
  }
  if (v.jump)
    ROS_WARN(
        "%d consecutive poses agree with each other and not with %s -> %s and odometry (d^2 %.1f): a jump, "
        "applied",
        options_.confirm_frames, options_.map_frame.c_str(), options_.odom_frame.c_str(), v.d2);
  if (v.applied) return "";
  char why[300];
  std::snprintf(why, sizeof why,
                "rejected by the odometry gate: Mahalanobis d^2 %.1f from %s -> %s and odometry exceeds "
                "gate_mahalanobis %.2f (%zu of confirm_frames %d consecutive poses agree)",
                v.d2, options_.map_frame.c_str(), options_.odom_frame.c_str(), options_.gate_mahalanobis,
                v.agreeing, options_.confirm_frames);
  return why;
}

void PosePublisher::sendMapToChild(const Outcome& outcome) {
  // No odometry: the pose itself, valid at the image stamp (not future-dated, not re-sent: the camera moves).
  geometry_msgs::TransformStamped t;
  t.header.frame_id = options_.map_frame;
  t.child_frame_id = outcome.result.child_frame_id;
  std::string parent;
  if (!parentIsFree(t.child_frame_id, &parent)) {
    ROS_WARN_THROTTLE(10.0,
                      "not publishing %s -> %s: %s already has the parent %s in tf (one parent per frame); set "
                      "~base_frame to the root of the camera's tree, or ~odom_frame",
                      options_.map_frame.c_str(), t.child_frame_id.c_str(), t.child_frame_id.c_str(), parent.c_str());
    return;
  }
  t.header.stamp = outcome.result.header.stamp;
  t.transform = transformToMsg(outcome.map_from_child);
  {
    std::lock_guard<std::mutex> lock(tf_mutex_);
    own_child_ = t.child_frame_id;
  }
  tf_broadcaster_.sendTransform(t);
}

std::optional<Pose> PosePublisher::odomFromCamera(const Outcome& outcome) const {
  try {
    return transformFromMsg(
        lookupAtStamp(options_.odom_frame, outcome.camera_frame, outcome.result.header.stamp).transform);
  } catch (const tf2::TransformException& e) {
    ROS_WARN_THROTTLE(5.0, "%s -> %s not updated: no tf %s -> %s at the image stamp: %s", options_.map_frame.c_str(),
                      options_.odom_frame.c_str(), options_.odom_frame.c_str(), outcome.camera_frame.c_str(), e.what());
    return std::nullopt;
  }
}

void PosePublisher::sendMapToOdom(const Outcome& outcome, const Pose& odom_from_camera) {
  const ::ros::Time stamp = outcome.result.header.stamp;
  std::string parent;
  if (!parentIsFree(options_.odom_frame, &parent)) {
    ROS_WARN_THROTTLE(10.0, "not publishing %s -> %s: %s already has the parent %s in tf (one parent per frame)",
                      options_.map_frame.c_str(), options_.odom_frame.c_str(), options_.odom_frame.c_str(),
                      parent.c_str());
    return;
  }
  // REP-105: map_from_odom = map_from_camera * camera_from_odom, future-dated like amcl's.
  geometry_msgs::TransformStamped t;
  t.header.frame_id = options_.map_frame;
  t.child_frame_id = options_.odom_frame;
  t.header.stamp = stamp + ::ros::Duration(options_.transform_tolerance);
  t.transform = transformToMsg(outcome.map_from_camera * odom_from_camera.inverse());
  std::lock_guard<std::mutex> lock(tf_mutex_);
  own_child_ = t.child_frame_id;
  map_from_odom_ = t;
  if (t.header.stamp == last_tf_stamp_) return;  // tf would reject a repeated stamp
  last_tf_stamp_ = std::max(last_tf_stamp_, t.header.stamp);
  tf_broadcaster_.sendTransform(t);
}

geometry_msgs::TransformStamped PosePublisher::lookupAtStamp(const std::string& target, const std::string& source,
                                                             const ::ros::Time& stamp) const {
  double gap = 0.0;
  geometry_msgs::TransformStamped t =
      tf_listener_->lookupWithGap(target, source, stamp, ::ros::Duration(options_.tf_lookup_timeout), &gap);
  if (options_.max_odom_gap > 0.0 && gap > options_.max_odom_gap) {
    char why[200];
    std::snprintf(why, sizeof why,
                  "tf interpolates across a gap of %.3f s between its samples at the image stamp (max_odom_gap "
                  "%.3f s: odometry dropped out or came late)",
                  gap, options_.max_odom_gap);
    throw tf2::LookupException(why);
  }
  return t;
}

std::optional<Pose> PosePublisher::slamPose(const std::string& camera_frame, const ::ros::Time& stamp, double max_gap,
                                            std::string* why) const {
  char text[300];
  try {
    // Stale: the newest transform is older than the stamp by more than max_gap: none will come in time.
    const geometry_msgs::TransformStamped newest =
        tf_buffer_->lookupTransform(options_.map_frame, camera_frame, ::ros::Time(0));
    if (!newest.header.stamp.isZero() && (stamp - newest.header.stamp).toSec() > max_gap) {
      std::snprintf(text, sizeof text,
                    "the newest tf %s -> %s is %.3f s older than the image (learn_max_tf_gap %.3f s)",
                    options_.map_frame.c_str(), camera_frame.c_str(), (stamp - newest.header.stamp).toSec(), max_gap);
      *why = text;
      return std::nullopt;
    }
    double gap = 0.0;
    bool wait = true;
    {
      std::lock_guard<std::mutex> lock(tf_mutex_);
      wait = newest.header.stamp.isZero() || newest.header.stamp != slam_waited_on_;
    }
    geometry_msgs::TransformStamped t;
    try {
      t = tf_listener_->lookupWithGap(options_.map_frame, camera_frame, stamp,
                                      ::ros::Duration(wait ? options_.tf_lookup_timeout : 0.0), &gap);
    } catch (const tf2::ExtrapolationException&) {
      if (wait && newest.header.stamp < stamp) {
        std::lock_guard<std::mutex> lock(tf_mutex_);
        slam_waited_on_ = newest.header.stamp;  // no later transform came: do not wait on it again
      }
      throw;
    }
    if (gap > max_gap) {
      std::snprintf(text, sizeof text,
                    "tf interpolates across a gap of %.3f s at the image stamp (learn_max_tf_gap %.3f s)", gap,
                    max_gap);
      *why = text;
      return std::nullopt;
    }
    std::string own;
    {
      std::lock_guard<std::mutex> lock(tf_mutex_);
      own = own_child_;
    }
    if (!own.empty()) {  // walk up from the camera: a link own -> map_frame is this node's
      std::string frame = camera_frame, parent;
      for (int depth = 0; depth < 100 && tf_buffer_->_getParent(frame, stamp, parent); ++depth) {
        if (frame == own && parent == options_.map_frame) {
          *why = "the tf chain goes through " + options_.map_frame + " -> " + own + ", which this node publishes";
          return std::nullopt;
        }
        frame = parent;
      }
    }
    return transformFromMsg(t.transform);
  } catch (const tf2::TransformException& e) {
    *why = std::string("no tf ") + options_.map_frame + " -> " + camera_frame + " at the image stamp: " + e.what();
    return std::nullopt;
  }
}

bool PosePublisher::parentIsFree(const std::string& child, std::string* parent) const {
  if (!tf_buffer_->_getParent(child, ::ros::Time(), *parent)) return true;  // not in tf yet
  return *parent == options_.map_frame;
}

void PosePublisher::resendLoop() {
  const double period = 1.0 / options_.tf_rate_hz;
  const std::chrono::duration<double> check(period / 4.0);
  ::ros::Time last;
  std::unique_lock<std::mutex> lock(resend_mutex_);
  while (!resend_wake_.wait_for(lock, check, [this] { return resend_stop_; })) {
    const ::ros::Time now = ::ros::Time::now();
    // A clock that went back (a looped bag under use_sim_time) starts the period afresh.
    if (!last.isZero() && now >= last && (now - last).toSec() < period) continue;
    last = now;
    resend(now);
  }
}

void PosePublisher::resend(const ::ros::Time& now) {
  try {
    std::lock_guard<std::mutex> lock(tf_mutex_);
    if (!map_from_odom_) return;
    const ::ros::Time stamp = now + ::ros::Duration(options_.transform_tolerance);
    if (stamp <= last_tf_stamp_) return;
    map_from_odom_->header.stamp = stamp;
    last_tf_stamp_ = stamp;
    tf_broadcaster_.sendTransform(*map_from_odom_);
  } catch (const std::exception& e) {
    ROS_WARN_THROTTLE(10.0, "tf re-send: %s", e.what());
  }
}

}  // namespace ros
}  // namespace btrf
