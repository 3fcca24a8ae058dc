#pragma once
// Hand-over of frames from the subscriber callback to the worker, keeping only the latest: a frame marked
// for processing replaces one still waiting (which is counted as dropped), so the worker never builds a
// backlog and the latency stays bounded by one processing time. setCapacity(n) lets up to n frames wait, in
// arrival order (the oldest is dropped beyond): the live learner's node, whose worker at times waits on tf or
// installs a model and then catches up (every frame is either learnt from or relocalized there). It also keeps
// the latest frame whether or not it is processed, for the relocalize service, and lets a caller wait for the
// next one.
// Independent of ROS (ages on the steady clock); thread-safe.
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>

namespace btrf {
namespace ros {

template <typename Job>
class LatestFrameSlot {
 public:
  struct Entry {
    Job job;
    uint64_t seq = 0;  // 1, 2, ... in arrival order
    std::chrono::steady_clock::time_point received;
  };

  // Stores job as the latest frame; when process is true (or requestNext() was called since the last
  // offer), it becomes the worker's pending frame. Returns its sequence number.
  uint64_t offer(Job job, bool process) {
    std::lock_guard<std::mutex> lock(mutex_);
    latest_ = Entry{std::move(job), ++seq_, std::chrono::steady_clock::now()};
    if (process || next_requested_) setPending(*latest_);
    arrived_.notify_all();
    return latest_->seq;
  }

  // Makes an already stored entry the pending one (e.g. the latest frame after a trigger).
  void submit(const Entry& entry) {
    std::lock_guard<std::mutex> lock(mutex_);
    setPending(entry);
  }

  // Frames that may wait for the worker, at most (1: the latest only, the default; 0 is taken as 1).
  void setCapacity(size_t capacity) {
    std::lock_guard<std::mutex> lock(mutex_);
    capacity_ = capacity < 1 ? 1 : capacity;
    while (pending_.size() > capacity_) {
      pending_.pop_front();
      ++dropped_;
    }
  }

  // The next offered frame will be processed whatever the offer says.
  void requestNext() {
    std::lock_guard<std::mutex> lock(mutex_);
    next_requested_ = true;
  }

  // Blocks until a frame is pending (true) or stop() was called (false).
  bool takePending(Entry* out) {
    std::unique_lock<std::mutex> lock(mutex_);
    work_.wait(lock, [this] { return stopped_ || !pending_.empty(); });
    if (stopped_) return false;
    *out = std::move(pending_.front());
    pending_.pop_front();
    return true;
  }

  std::optional<Entry> latest() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return latest_;
  }

  // Waits up to timeout for a frame with a sequence number above after_seq.
  template <typename Duration>
  std::optional<Entry> waitNewer(uint64_t after_seq, Duration timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    const bool ok = arrived_.wait_for(lock, timeout, [&] { return stopped_ || (latest_ && latest_->seq > after_seq); });
    if (!ok || stopped_) return std::nullopt;
    return latest_;
  }

  uint64_t lastSeq() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return seq_;
  }
  uint64_t dropped() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return dropped_;
  }

  void stop() {
    std::lock_guard<std::mutex> lock(mutex_);
    stopped_ = true;
    work_.notify_all();
    arrived_.notify_all();
  }

 private:
  void setPending(const Entry& entry) {
    next_requested_ = false;
    for (const Entry& e : pending_)
      if (e.seq == entry.seq) return;  // waiting already
    if (pending_.size() >= capacity_) {
      pending_.pop_front();
      ++dropped_;
    }
    pending_.push_back(entry);
    work_.notify_one();
  }

  mutable std::mutex mutex_;
  std::condition_variable work_, arrived_;
  std::optional<Entry> latest_;
  std::deque<Entry> pending_;  // oldest first
  size_t capacity_ = 1;
  uint64_t seq_ = 0, dropped_ = 0;
  bool next_requested_ = false, stopped_ = false;
};

}  // namespace ros
}  // namespace btrf
