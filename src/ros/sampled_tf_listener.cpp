// SampledTfListener: tf2_ros::TransformListener's job plus a record of each dynamic transform's sample stamps.
#include "btrf/ros/sampled_tf_listener.h"

#include <algorithm>
#include <limits>
#include <vector>

#include <tf2/exceptions.h>

namespace btrf {
namespace ros {

void SampleTimes::add(const ::ros::Time& stamp, const ::ros::Duration& keep) {
  if (stamps_.empty() || stamps_.back() < stamp) {
    stamps_.push_back(stamp);
  } else {  // late or out of order: into its place, once
    const auto it = std::lower_bound(stamps_.begin(), stamps_.end(), stamp);
    if (it != stamps_.end() && *it == stamp) return;
    stamps_.insert(it, stamp);
  }
  // As tf2's cache: samples older than the newest less the cache time are gone.
  while (stamps_.front() + keep < stamps_.back()) stamps_.pop_front();
}

double SampleTimes::gapAt(const ::ros::Time& stamp) const {
  const auto after = std::lower_bound(stamps_.begin(), stamps_.end(), stamp);
  if (after != stamps_.end() && *after == stamp) return 0.0;
  if (after == stamps_.end() || after == stamps_.begin()) return std::numeric_limits<double>::infinity();
  return (*after - *(after - 1)).toSec();
}

SampledTfListener::SampledTfListener(tf2_ros::Buffer* buffer, const ::ros::NodeHandle& nh) : buffer_(buffer), nh_(nh) {
  // As tf2_ros::TransformListener with its spin thread: without this, a lookup with a timeout returns at once
  // (tf2_ros logs "Do not call canTransform or lookupTransform with a timeout ...") instead of waiting.
  buffer_->setUsingDedicatedThread(true);
  nh_.setCallbackQueue(&queue_);
  tf_sub_ = nh_.subscribe<tf2_msgs::TFMessage>(
      "/tf", 100, [this](const ::ros::MessageEvent<const tf2_msgs::TFMessage>& e) { onMessage(e, false); });
  tf_static_sub_ = nh_.subscribe<tf2_msgs::TFMessage>(
      "/tf_static", 100, [this](const ::ros::MessageEvent<const tf2_msgs::TFMessage>& e) { onMessage(e, true); });
  thread_ = std::thread([this] {
    while (!stop_ && nh_.ok()) queue_.callAvailable(::ros::WallDuration(0.01));
  });
}

SampledTfListener::~SampledTfListener() {
  tf_sub_.shutdown();
  tf_static_sub_.shutdown();
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void SampledTfListener::onMessage(const ::ros::MessageEvent<const tf2_msgs::TFMessage>& event, bool is_static) {
  const ::ros::Time now = ::ros::Time::now();
  std::lock_guard<std::mutex> lock(mutex_);
  if (now < last_update_) {  // a bag looped or the simulation restarted: what tf held is from another time line
    ROS_WARN("tf: ROS time jumped back %.3f s; clearing the tf buffer", (last_update_ - now).toSec());
    buffer_->clear();
    samples_.clear();
  }
  last_update_ = now;
  const std::string authority = event.getPublisherName();
  for (const geometry_msgs::TransformStamped& t : event.getConstMessage()->transforms) add(t, authority, is_static);
}

void SampledTfListener::add(const geometry_msgs::TransformStamped& t, const std::string& authority, bool is_static) {
  try {
    if (!buffer_->setTransform(t, authority, is_static)) return;  // rejected (tf2 says why)
  } catch (const tf2::TransformException& e) {
    ROS_ERROR("tf: cannot use the transform %s -> %s from %s: %s", t.header.frame_id.c_str(), t.child_frame_id.c_str(),
              authority.c_str(), e.what());
    return;
  }
  if (!is_static) samples_[t.child_frame_id].add(t.header.stamp, buffer_->getCacheLength());
}

geometry_msgs::TransformStamped SampledTfListener::lookupWithGap(const std::string& target, const std::string& source,
                                                                 const ::ros::Time& stamp,
                                                                 const ::ros::Duration& timeout, double* gap_s) {
  // Wait (without the lock, which the callback needs to add what we wait for), then look up again under it:
  // the transform and the samples it came from are then one state.
  // Only frames connected now can become connected at the stamp within the timeout; waiting on others costs the
  // whole timeout every frame.
  if (timeout > ::ros::Duration(0) && buffer_->canTransform(target, source, ::ros::Time(0)))
    buffer_->lookupTransform(target, source, stamp, timeout);
  std::lock_guard<std::mutex> lock(mutex_);
  geometry_msgs::TransformStamped t = buffer_->lookupTransform(target, source, stamp);
  *gap_s = interpolationGap(*buffer_, samples_, target, source, stamp);
  return t;
}

double interpolationGap(const tf2::BufferCore& buffer, const SampleRecord& samples, const std::string& target,
                        const std::string& source, const ::ros::Time& stamp) {
  if (stamp.isZero()) return 0.0;  // the latest transform: nothing is interpolated
  // Each frame's ancestors at the stamp; the links traversed are those below the common ancestor.
  const auto ancestors = [&](const std::string& frame) {
    std::vector<std::string> chain{frame};
    std::string parent;
    while (chain.size() < 1000 && buffer._getParent(chain.back(), stamp, parent)) chain.push_back(parent);
    return chain;
  };
  const std::vector<std::string> up = ancestors(source), down = ancestors(target);
  double gap = 0.0;
  const auto links = [&](const std::vector<std::string>& chain, const std::vector<std::string>& other) {
    for (const std::string& child : chain) {
      if (std::find(other.begin(), other.end(), child) != other.end()) break;  // the common ancestor
      const auto found = samples.find(child);
      if (found != samples.end() && !found->second.empty()) gap = std::max(gap, found->second.gapAt(stamp));
    }
  };
  links(up, down);
  links(down, up);
  return gap;
}

}  // namespace ros
}  // namespace btrf
