#pragma once
// ~lazy_subscribe: the camera topics are subscribed to only while they are needed: while a ~relocalize call waits
// for a frame, while a tracking_lost trigger waits for its frame, for linger_s after either, and in continuous mode
// whenever `continuous_needs()` says so (publish_tf, or an output with a subscriber). Off (enabled false): the
// cameras stay subscribed and every call here does nothing.
#include <atomic>
#include <functional>
#include <mutex>

#include <ros/ros.h>

#include "frame_input.h"

namespace btrf {
namespace ros {

class LazySubscription {
 public:
  LazySubscription(bool enabled, bool continuous, double linger_s, std::function<bool()> continuous_needs)
      : enabled_(enabled), continuous_(continuous), linger_s_(linger_s), continuous_needs_(std::move(continuous_needs)) {}
  ~LazySubscription() { stop(); }
  bool enabled() const { return enabled_; }
  // Whether the cameras are needed now (at start: whether FrameInput subscribes at once).
  bool needed() const;
  // From now on the calls (un)subscribe `input`, also every 0.25 s from a timer of nh's.
  void start(FrameInput& input, ::ros::NodeHandle& nh);
  void stop();  // the timer; waits for a callback in progress
  void update();

  // A ~relocalize call waiting for a frame: subscribed while it lives, and linger_s after.
  class Waiting {
   public:
    explicit Waiting(LazySubscription& lazy) : lazy_(lazy) {
      ++lazy_.waiting_;
      lazy_.update();
    }
    ~Waiting();
    Waiting(const Waiting&) = delete;
    Waiting& operator=(const Waiting&) = delete;

   private:
    LazySubscription& lazy_;
  };
  // tracking_lost asked for a frame (on_demand): subscribed until triggerServed() and linger_s after.
  void triggerPending() {
    trigger_pending_ = true;
    update();
  }
  void triggerServed() {
    if (trigger_pending_.exchange(false)) linger_until_s_ = steadySeconds() + linger_s_;
  }

 private:
  const bool enabled_, continuous_;
  const double linger_s_;
  std::function<bool()> continuous_needs_;
  FrameInput* input_ = nullptr;  // set by start()
  std::atomic<int> waiting_{0};
  std::atomic<bool> trigger_pending_{false};
  std::atomic<double> linger_until_s_{0.0};  // steady seconds
  std::mutex mutex_;                          // update()
  ::ros::WallTimer timer_;
};

}  // namespace ros
}  // namespace btrf
