// RelocalizerNodelet: processing of one frame and its outputs (~result, ~pose, tf).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <tf2/exceptions.h>

#include "btrf/error.h"
#include "btrf/ros/conversions.h"
#include "btrf/ros/relocalizer_nodelet.h"

namespace btrf {
namespace ros {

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

RelocalizerNodelet::Outcome RelocalizerNodelet::process(const Slot::Entry& entry) {
  std::lock_guard<std::mutex> processing(process_mutex_);
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    if (last_outcome_ && last_outcome_->seq == entry.seq) return *last_outcome_;  // already answered
  }
  const std::shared_ptr<const Relocalizer> relocalizer = this->relocalizer();
  const std::shared_ptr<const RgbRelocalizer> rgb = rgbRelocalizer();
  Outcome outcome;
  if (relocalizer) {
    outcome = relocalizeFrame(
        entry, [&](const RgbdFrame& f) { return relocalizer->relocalize(f); }, relocalizer->forest().camera());
  } else if (rgb) {
    outcome = relocalizeFrame(
        entry, [&](const RgbdFrame& f) { return rgb->relocalize(f); }, rgb->forest().camera());
  } else {
    outcome.seq = entry.seq;
    outcome.result.header.stamp = entry.job.color->header.stamp;
    outcome.result.header.frame_id = options_.map_frame;
    std::lock_guard<std::mutex> lock(model_mutex_);
    outcome.result.failure_reason = "no model loaded: " + model_status_;
  }
  publishOutcome(&outcome);
  std::lock_guard<std::mutex> lock(cache_mutex_);
  last_outcome_ = outcome;
  return outcome;
}

RelocalizerNodelet::Outcome RelocalizerNodelet::relocalizeFrame(
    const Slot::Entry& entry, const std::function<RelocalizationResult(const RgbdFrame&)>& relocalize,
    const CameraModel& model_camera) {
  const Frame& in = entry.job;
  Outcome out;
  out.seq = entry.seq;
  out.camera_frame = in.color->header.frame_id;
  btrf_relocalization::RelocalizationResult& msg = out.result;
  msg.header.stamp = in.color->header.stamp;
  msg.header.frame_id = options_.map_frame;
  msg.child_frame_id = options_.base_frame.empty() ? out.camera_frame : options_.base_frame;
  RgbdFrame frame;
  try {
    if (out.camera_frame.empty()) throw Error("the colour image has an empty frame_id: the pose would have no frame");
    frame = frameFromMessages(*in.color, *in.info, in.depth.get());
  } catch (const std::exception& e) {
    msg.failure_reason = e.what();
    return out;
  }
  checkCameraOnce(*in.info, frame.camera, model_camera);
  RelocalizationResult r = relocalize(frame);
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
  msg.total_ms = r.timings.total_ms;
  if (r.inliers == 0) return out;
  out.map_from_camera = r.world_from_camera;  // the model's world frame is the map frame
  out.map_from_child = out.map_from_camera;
  if (!options_.base_frame.empty()) {
    try {
      const geometry_msgs::TransformStamped camera_from_base =
          lookupAtStamp(out.camera_frame, options_.base_frame, msg.header.stamp);
      out.map_from_child = out.map_from_camera * transformFromMsg(camera_from_base.transform);
    } catch (const tf2::TransformException& e) {
      msg.success = false;
      msg.failure_reason = "no tf from " + out.camera_frame + " to base_frame " + options_.base_frame +
                           " at the image stamp: " + e.what();
      return out;
    }
  }
  msg.pose.pose = poseToMsg(out.map_from_child);
  covarianceToMsg(covarianceForPosition(r.covariance, out.map_from_child.translation()), &msg.pose.covariance);
  if (msg.success) {
    out.pose.header = msg.header;
    out.pose.pose = msg.pose;
    if (inliers_pub_.getNumSubscribers() > 0) out.inlier_points = std::move(r.inlier_world_points);
  }
  return out;
}

void RelocalizerNodelet::checkCameraOnce(const sensor_msgs::CameraInfo& info, const CameraModel& frame_camera,
                                         const CameraModel& model_camera) {
  if (camera_checked_.exchange(true)) return;
  const double scale = frame_camera.fx / model_camera.fx;
  if (std::abs(scale - 1.0) > 1e-3) {
    NODELET_INFO(
        "camera_info fx = %.2f differs from the model's training fx = %.2f: feature offsets are scaled "
        "by %.4f",
        frame_camera.fx, model_camera.fx, scale);
  }
  if (hasDistortion(info))
    NODELET_WARN(
        "camera_info has non-zero distortion coefficients: the relocalizer assumes rectified images "
        "(subscribe to image_rect topics); distortion is ignored");
}

void RelocalizerNodelet::publishOutcome(Outcome* outcome) {
  btrf_relocalization::RelocalizationResult& msg = outcome->result;
  msg.frames_dropped = static_cast<uint32_t>(slot_.dropped());
  msg.latency_ms = (::ros::Time::now() - msg.header.stamp).toSec() * 1e3;
  result_pub_.publish(msg);
  statistics_.add(msg.success, msg.latency_ms, msg.total_ms);
  if (!msg.success) {
    NODELET_INFO_THROTTLE(5.0, "no pose for the frame of %.3f: %s", msg.header.stamp.toSec(),
                          msg.failure_reason.c_str());
    return;
  }
  pose_pub_.publish(outcome->pose);
  if (!outcome->inlier_points.empty() && inliers_pub_.getNumSubscribers() > 0) {
    inliers_pub_.publish(pointsToCloud(outcome->inlier_points, msg.header));
    outcome->inlier_points.clear();  // not kept in the cache
  }
  updateTf(*outcome);
}

void RelocalizerNodelet::updateTf(const Outcome& outcome) {
  if (!options_.publish_tf) return;
  const ::ros::Time stamp = outcome.result.header.stamp;
  geometry_msgs::TransformStamped t;
  t.header.frame_id = options_.map_frame;
  std::string parent;
  if (options_.odom_frame.empty()) {
    // No odometry: the pose itself, valid at the image stamp (not future-dated, not re-sent: the camera moves).
    t.child_frame_id = outcome.result.child_frame_id;
    if (!parentIsFree(t.child_frame_id, &parent)) {
      NODELET_WARN_THROTTLE(10.0,
                            "not publishing %s -> %s: %s already has the parent %s in tf (one parent per "
                            "frame); set ~base_frame to the root of the camera's tree, or ~odom_frame",
                            options_.map_frame.c_str(), t.child_frame_id.c_str(), t.child_frame_id.c_str(),
                            parent.c_str());
      return;
    }
    t.header.stamp = stamp;
    t.transform = transformToMsg(outcome.map_from_child);
    tf_broadcaster_->sendTransform(t);
    return;
  }
  Pose odom_from_camera;
  try {
    odom_from_camera = transformFromMsg(lookupAtStamp(options_.odom_frame, outcome.camera_frame, stamp).transform);
  } catch (const tf2::TransformException& e) {
    NODELET_WARN_THROTTLE(5.0, "%s -> %s not updated: no tf %s -> %s at the image stamp: %s",
                          options_.map_frame.c_str(), options_.odom_frame.c_str(), options_.odom_frame.c_str(),
                          outcome.camera_frame.c_str(), e.what());
    return;
  }
  if (!parentIsFree(options_.odom_frame, &parent)) {
    NODELET_WARN_THROTTLE(10.0, "not publishing %s -> %s: %s already has the parent %s in tf (one parent per frame)",
                          options_.map_frame.c_str(), options_.odom_frame.c_str(), options_.odom_frame.c_str(),
                          parent.c_str());
    return;
  }
  // REP-105: map_from_odom = map_from_camera * camera_from_odom, future-dated like amcl's.
  t.child_frame_id = options_.odom_frame;
  t.header.stamp = stamp + ::ros::Duration(options_.transform_tolerance);
  t.transform = transformToMsg(outcome.map_from_camera * odom_from_camera.inverse());
  std::lock_guard<std::mutex> lock(tf_mutex_);
  map_from_odom_ = t;
  if (t.header.stamp == last_tf_stamp_) return;  // tf would reject a repeated stamp
  last_tf_stamp_ = std::max(last_tf_stamp_, t.header.stamp);
  tf_broadcaster_->sendTransform(t);
}

geometry_msgs::TransformStamped RelocalizerNodelet::lookupAtStamp(const std::string& target, const std::string& source,
                                                                  const ::ros::Time& stamp) {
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

bool RelocalizerNodelet::parentIsFree(const std::string& child, std::string* parent) const {
  if (!tf_buffer_->_getParent(child, ::ros::Time(), *parent)) return true;  // not in tf yet
  return *parent == options_.map_frame;
}

void RelocalizerNodelet::tfTimerCallback(const ::ros::TimerEvent&) {
  try {
    std::lock_guard<std::mutex> lock(tf_mutex_);
    if (!map_from_odom_) return;
    const ::ros::Time stamp = ::ros::Time::now() + ::ros::Duration(options_.transform_tolerance);
    if (stamp <= last_tf_stamp_) return;
    map_from_odom_->header.stamp = stamp;
    last_tf_stamp_ = stamp;
    tf_broadcaster_->sendTransform(*map_from_odom_);
  } catch (const std::exception& e) {
    NODELET_WARN_THROTTLE(10.0, "tf timer: %s", e.what());
  }
}

}  // namespace ros
}  // namespace btrf
