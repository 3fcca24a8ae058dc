#include "lazy_subscription.h"

namespace btrf {
namespace ros {

LazySubscription::Waiting::~Waiting() {
  lazy_.linger_until_s_ = steadySeconds() + lazy_.linger_s_;
  --lazy_.waiting_;
}

bool LazySubscription::needed() const {
  if (waiting_ > 0 || trigger_pending_ || steadySeconds() < linger_until_s_) return true;
  return continuous_ && continuous_needs_();
}

void LazySubscription::start(FrameInput& input, ::ros::NodeHandle& nh) {
  if (!enabled_) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    input_ = &input;
  }
  timer_ = nh.createWallTimer(::ros::WallDuration(0.25), [this](const ::ros::WallTimerEvent&) {
    try {
      update();
    } catch (const std::exception& e) {
      ROS_WARN_THROTTLE(30.0, "lazy subscription: %s", e.what());
    }
  });
}

void LazySubscription::stop() { timer_.stop(); }

void LazySubscription::update() {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  if (!input_) return;
  const bool on = needed();
  if (on == input_->subscribed()) return;
  input_->setSubscribed(on);
  ROS_DEBUG("lazy_subscribe: %s the cameras", on ? "subscribed to" : "unsubscribed from");
}

}  // namespace ros
}  // namespace btrf
