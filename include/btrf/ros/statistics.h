#pragma once
// Processing statistics over a sliding time window, for diagnostics: rate, latency, success ratio.
// Thread-safe.
#include <algorithm>
#include <chrono>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include <diagnostic_updater/DiagnosticStatusWrapper.h>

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

// The summary's fields as /diagnostics key-values.
inline void addToStatus(const ProcessingStatistics::Summary& s, diagnostic_updater::DiagnosticStatusWrapper* status) {
  status->add("frames processed in window", s.frames);
  status->addf("processing rate (Hz)", "%.2f", s.rate_hz);
  status->addf("latency median (ms)", "%.1f", s.latency_ms_median);
  status->addf("latency max (ms)", "%.1f", s.latency_ms_max);
  status->addf("processing median (ms)", "%.1f", s.processing_ms_median);
  status->addf("success ratio", "%.2f", s.success_ratio);
}

// The status line: ERROR without a model, WARN when continuous mode processes nothing or most frames fail.
inline void summarize(bool model_loaded, bool continuous, const ProcessingStatistics::Summary& s,
                      const std::string& input, diagnostic_updater::DiagnosticStatusWrapper* status) {
  using diagnostic_msgs::DiagnosticStatus;
  if (!model_loaded)
    status->summary(DiagnosticStatus::ERROR, "no model loaded");
  else if (continuous && s.frames == 0)
    status->summary(DiagnosticStatus::WARN, "no frame processed: " + input);
  else if (s.frames > 0 && s.success_ratio < 0.5)
    status->summary(DiagnosticStatus::WARN, "most frames give no pose");
  else
    status->summary(DiagnosticStatus::OK, continuous ? "relocalizing" : "waiting for a trigger");
}

}  // namespace ros
}  // namespace btrf
