#pragma once
// Processing statistics over a sliding time window, for diagnostics: rate, latency, success ratio.
// Thread-safe.
#include <algorithm>
#include <chrono>
#include <deque>
#include <mutex>
#include <vector>

namespace btrf {
namespace ros {

class ProcessingStatistics {
 public:
  struct Summary {
    int frames = 0;        // processed in the window
    double rate_hz = 0.0;  // frames / window
    double success_ratio = 0.0;
    double latency_ms_median = 0.0;  // image stamp to publication
    double latency_ms_max = 0.0;
    double processing_ms_median = 0.0;
  };

  explicit ProcessingStatistics(double window_s = 10.0) : window_(window_s) {}

  void setWindow(double window_s) {
    std::lock_guard<std::mutex> lock(mutex_);
    window_ = std::chrono::duration<double>(window_s);
  }

  void add(bool success, double latency_ms, double processing_ms) {
    std::lock_guard<std::mutex> lock(mutex_);
    samples_.push_back({Clock::now(), success, latency_ms, processing_ms});
    prune(Clock::now());
  }

  Summary summary() {
    std::lock_guard<std::mutex> lock(mutex_);
    prune(Clock::now());
    Summary s;
    s.frames = static_cast<int>(samples_.size());
    if (samples_.empty()) return s;
    std::vector<double> latency, processing;
    int ok = 0;
    for (const Sample& x : samples_) {
      ok += x.success ? 1 : 0;
      latency.push_back(x.latency_ms);
      processing.push_back(x.processing_ms);
    }
    s.rate_hz = s.frames / window_.count();
    s.success_ratio = static_cast<double>(ok) / s.frames;
    s.latency_ms_median = median(&latency);
    s.latency_ms_max = *std::max_element(latency.begin(), latency.end());
    s.processing_ms_median = median(&processing);
    return s;
  }

 private:
  using Clock = std::chrono::steady_clock;
  struct Sample {
    Clock::time_point t;
    bool success;
    double latency_ms, processing_ms;
  };
  void prune(Clock::time_point now) {
    while (!samples_.empty() && now - samples_.front().t > window_) samples_.pop_front();
  }
  static double median(std::vector<double>* v) {
    std::nth_element(v->begin(), v->begin() + v->size() / 2, v->end());
    return (*v)[v->size() / 2];
  }

  std::mutex mutex_;
  std::chrono::duration<double> window_;
  std::deque<Sample> samples_;
};

}  // namespace ros
}  // namespace btrf
