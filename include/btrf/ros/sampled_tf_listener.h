#pragma once
// A tf listener that also remembers when each transform on /tf was sampled, so that a lookup can tell how far
// apart the two samples it interpolated between were. tf2 interpolates between the samples around the
// requested stamp however far apart they are: after odometry drops out for 2 s, or when its samples arrive
// late, odom -> camera at a stamp inside the hole is a blend of poses seconds apart, and a map -> odom built
// from it is wrong by as much as the camera moved (the soak test measured 1.3 m / 68 deg). The relocalizer
// publishes no map -> odom from such a lookup (README, tf: max_odom_gap).
//
// It replaces tf2_ros::TransformListener for its buffer: /tf and /tf_static are read on a queue and thread of
// its own (as tf2_ros's with spin_thread), and each message's transforms enter the buffer and the sample
// record under one lock, so lookupWithGap() sees both in the same state.
#include <atomic>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>

#include <geometry_msgs/TransformStamped.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <tf2/buffer_core.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/buffer.h>

namespace btrf {
namespace ros {

// The sample stamps of one dynamic transform (a child frame on /tf), sorted, pruned to the buffer's cache time.
class SampleTimes {
 public:
  void add(const ::ros::Time& stamp, const ::ros::Duration& keep);
  // How far apart the samples tf2 interpolates between at `stamp` are: 0 when a sample is at the stamp,
  // infinity when the stamp is not between two samples (none before or none after it).
  double gapAt(const ::ros::Time& stamp) const;
  bool empty() const { return stamps_.empty(); }

 private:
  std::deque<::ros::Time> stamps_;
};

using SampleRecord = std::map<std::string, SampleTimes>;  // by child frame, dynamic transforms only

// The widest spacing of the samples that buffer.lookupTransform(target, source, stamp) interpolates between,
// over the links of the chain that `samples` holds (the others are static): 0 when every moving link has a
// sample at the stamp.
double interpolationGap(const tf2::BufferCore& buffer, const SampleRecord& samples, const std::string& target,
                        const std::string& source, const ::ros::Time& stamp);

class SampledTfListener {
 public:
  // Subscribes with a copy of `nh` (on its own callback queue) and fills `buffer`, which must outlive this.
  SampledTfListener(tf2_ros::Buffer* buffer, const ::ros::NodeHandle& nh);
  ~SampledTfListener();
  SampledTfListener(const SampledTfListener&) = delete;
  SampledTfListener& operator=(const SampledTfListener&) = delete;

  // target <- source at `stamp`, waiting up to `timeout` for it (tf2_ros::Buffer::lookupTransform) when the two
  // frames are connected in tf now (a later sample may still come: odometry a little behind the image); frames
  // that are not (no SLAM or odometry publishes them) fail at once, never after the timeout, so that a relocalizer
  // beside no odometry keeps the camera's rate (2026-12-25: 7.5 Hz at a 0.1 s timeout before). *gap_s
  // receives the widest spacing of the samples interpolated between over the chain's dynamic links (0 when
  // every link has a sample at the stamp or is static). Throws tf2::TransformException as tf2 does.
  geometry_msgs::TransformStamped lookupWithGap(const std::string& target, const std::string& source,
                                                const ::ros::Time& stamp, const ::ros::Duration& timeout,
                                                double* gap_s);

 private:
  void onMessage(const ::ros::MessageEvent<const tf2_msgs::TFMessage>& event, bool is_static);
  void add(const geometry_msgs::TransformStamped& t, const std::string& authority, bool is_static);

  tf2_ros::Buffer* buffer_;
  std::mutex mutex_;         // the buffer's contents and samples_ change together under it
  SampleRecord samples_;     // /tf only (static transforms do not move)
  ::ros::Time last_update_;  // ROS time of the last message: a jump back clears all
  ::ros::CallbackQueue queue_;
  ::ros::NodeHandle nh_;
  ::ros::Subscriber tf_sub_, tf_static_sub_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace ros
}  // namespace btrf
