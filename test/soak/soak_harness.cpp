// Soak harness of the relocalizer (scripts/soak.sh, test/soak/soak.launch; README, Reliability). Two roles:
//
//  ~role: stream  plays a camera: frames of the fixture scene (test/ros/fixture_scene.h) at ~rate_hz for
//                 ~duration_s, a corrupted frame every ~corrupt_every_s (cycling through the kinds below),
//                 odom -> camera in tf with a known drift (sometimes missing or late), and watches the node:
//                 every ~result is matched to the frame it answers; a corrupted frame must fail with a
//                 reason, map -> odom must never be wrong, results must keep coming (no deadlock), the
//                 relocalizer's process must stay alive (no crash) and its resident memory bounded. With
//                 ~restart_at_s > 0 it kills the nodelet manager at that time (roslaunch respawns it) and
//                 checks that results resume.
//  ~role: service calls ~relocalize without pause, and every ~load_model_every_s replaces the model file by
//                 a truncated one during ~load_model (the old model must stay in use), then restores it.
//
// Each role writes a JSON summary to ~summary with "ok" and the reasons when not ok; the exit status is 0
// when ok.
#include <signal.h>
#include <sys/types.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <dirent.h>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <boost/make_shared.hpp>
#include <opencv2/imgproc.hpp>
#include <ros/ros.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/transform_broadcaster.h>

#include <btrf_relocalization/LoadModel.h>
#include <btrf_relocalization/RelocalizationResult.h>
#include <btrf_relocalization/Relocalize.h>

#include "btrf/geometry/pose.h"
#include "btrf/ros/conversions.h"
#include "fixture_scene.h"

namespace {

using btrf_relocalization::RelocalizationResult;
using Clock = std::chrono::steady_clock;

constexpr char kCameraFrame[] = "camera_rgb_optical_frame";

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

double percentile(std::vector<double> v, double p) {  // nearest rank
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * v.size()));
  return v[std::min(v.size() - 1, rank == 0 ? 0 : rank - 1)];
}

std::string jsonEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    out += c;
  }
  return out;
}

// Pid of the process whose command line holds `needle` as one argument (e.g. "__name:=soak_manager"), or -1.
pid_t findProcess(const std::string& needle) {
  DIR* proc = opendir("/proc");
  if (!proc) return -1;
  pid_t found = -1;
  while (dirent* e = readdir(proc)) {
    const pid_t pid = static_cast<pid_t>(std::atoi(e->d_name));
    if (pid <= 0) continue;
    std::ifstream in("/proc/" + std::string(e->d_name) + "/cmdline", std::ios::binary);
    std::string arg;
    while (std::getline(in, arg, '\0'))
      if (arg == needle) found = pid;
    if (found > 0) break;
  }
  closedir(proc);
  return found;
}

// Resident memory of a process in kB (VmRSS), or -1 when it is gone.
long residentKb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6);
  return -1;
}

// ------------------------------------------------------------------ stream role

enum Kind {
  kGood,
  kWrongEncoding,     // colour "bgr16" (16-bit colour is not supported) with bgr8 data
  kTruncated,         // colour data cut to half
  kZeroDepth,         // every depth pixel 0 (16UC1: invalid)
  kNanDepth,          // every depth pixel NaN (32FC1: invalid)
  kSizeMismatch,      // depth at half the colour size
  kInfoMismatch,      // camera_info of another size than the images
  kOutOfOrder,        // the good frame of two ticks back again, stamped 1 us after it: older than its predecessor
  kStampJumpBack,     // three seconds of the frames sent 5 s earlier, with their stamps, as when a bag loops
  kResolutionChange,  // images and camera_info at 160x120 for one second
  kKindCount
};
const char* const kKindNames[kKindCount] = {"good",         "wrong_encoding", "truncated",   "zero_depth",
                                            "nan_depth",    "size_mismatch",  "info_mismatch", "out_of_order",
                                            "stamp_jump_back", "resolution_change"};
// Kinds whose frames the node cannot use: each must give a failure with a reason, never a pose.
bool mustFail(Kind k) { return k >= kWrongEncoding && k <= kInfoMismatch; }

using Messages = btrf::ros::FrameMessages;

Messages toMessages(const btrf::RgbdFrame& f, bool millimetres) {
  std_msgs::Header header;
  header.frame_id = kCameraFrame;
  btrf::ros::FrameMessageOptions o;
  o.depth_millimetres = millimetres;
  return btrf::ros::frameToMessages(f, header, o);
}

btrf::RgbdFrame halfSize(const btrf::RgbdFrame& f) {
  btrf::RgbdFrame h = f;
  cv::resize(f.color, h.color, cv::Size(f.color.cols / 2, f.color.rows / 2), 0, 0, cv::INTER_AREA);
  cv::resize(f.depth, h.depth, h.color.size(), 0, 0, cv::INTER_NEAREST);
  h.camera.width /= 2;
  h.camera.height /= 2;
  h.camera.fx /= 2;
  h.camera.fy /= 2;
  h.camera.cx /= 2;
  h.camera.cy /= 2;
  return h;
}

struct Sent {
  Kind kind = kGood;
  int frame = 0;            // scene frame index
  bool odom_withheld = false;
  bool has_pose = false;    // its result gave a pose: map_from_camera
  btrf::Pose map_from_camera = btrf::Pose::Identity();
};

class Stream {
 public:
  Stream() : pnh_("~") {
    pnh_.param("duration_s", duration_s_, 600.0);
    pnh_.param("rate_hz", rate_hz_, 30.0);
    pnh_.param("corrupt_every_s", corrupt_every_s_, 3.0);
    pnh_.param("restart_at_s", restart_at_s_, -1.0);
    pnh_.param("process", process_, std::string("__name:=soak_manager"));
    pnh_.param("summary", summary_path_, std::string("soak_stream.json"));
    pnh_.param("odom", odom_, true);
    pnh_.param("max_rss_growth_pct", max_rss_growth_pct_, 10.0);
    // The true map -> odom: 1 m and 30 deg off, so that a transform built from a wrong or missing
    // odom -> camera could not pass for a right one.
    map_from_odom_ = btrf::Pose::Identity();
    map_from_odom_.linear() = Eigen::AngleAxisd(30.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    map_from_odom_.translation() = Eigen::Vector3d(1.0, -0.5, 0.2);
    const btrf::SyntheticScene& scene = btrf_test::fixtureScene();
    for (int i = 0; i < scene.frameCount(); ++i) {
      const btrf::RgbdFrame f = scene.render(i);
      poses_.push_back(btrf::Pose(f.world_from_camera));
      full_.push_back(toMessages(f, i % 2 == 0));  // both depth encodings
      half_.push_back(toMessages(halfSize(f), false));
    }
    color_pub_ = nh_.advertise<sensor_msgs::Image>("/camera/rgb/image_raw", 5);
    info_pub_ = nh_.advertise<sensor_msgs::CameraInfo>("/camera/rgb/camera_info", 5);
    depth_pub_ = nh_.advertise<sensor_msgs::Image>("/camera/depth_registered/image_raw", 5);
    result_sub_ = nh_.subscribe("/relocalizer/result", 100, &Stream::onResult, this);
    tf_sub_ = nh_.subscribe("/tf", 1000, &Stream::onTf, this);
  }

  int run() {
    // Wait for the relocalizer (its process and its subscriptions).
    const Clock::time_point wait0 = Clock::now();
    while (ros::ok() && secondsSince(wait0) < 60.0 &&
           (color_pub_.getNumSubscribers() == 0 || depth_pub_.getNumSubscribers() == 0 ||
            info_pub_.getNumSubscribers() == 0 || result_sub_.getNumPublishers() == 0))
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    pid_ = findProcess(process_);
    if (pid_ <= 0 || color_pub_.getNumSubscribers() == 0) {
      fail("the relocalizer did not come up within 60 s (process '" + process_ + "')");
      return finish();
    }
    ROS_INFO("soak: relocalizer process %d, streaming %.0f s at %.0f Hz", pid_, duration_s_, rate_hz_);
    t0_ = Clock::now();
    std::thread rss([this] { sampleMemory(); });
    const double period = 1.0 / rate_hz_;
    const int corrupt_every = std::max(1, static_cast<int>(std::lround(corrupt_every_s_ * rate_hz_)));
    int corruption = 0;
    Kind burst = kGood;
    int burst_left = 0;
    bool restarted = false;
    for (long tick = 0; ros::ok(); ++tick) {
      const double t = secondsSince(t0_);
      if (t >= duration_s_) break;
      if (restart_at_s_ > 0.0 && !restarted && t >= restart_at_s_) {
        restarted = true;
        restartManager();
      }
      Kind kind = kGood;
      if (burst_left > 0) {
        kind = burst;
        --burst_left;
      } else if (tick > 0 && tick % corrupt_every == 0) {
        // A burst of each kind, so that some of its frames reach the worker (the others are dropped while
        // it is busy, as any frame): 0.2 s of a corruption, one out-of-order frame, 3 s of a loop, 1 s of
        // the other resolution.
        kind = static_cast<Kind>(1 + corruption++ % (kKindCount - 1));
        burst = kind;
        burst_left = kind == kOutOfOrder ? 0
                     : kind == kStampJumpBack ? static_cast<int>(3 * rate_hz_) - 1
                     : kind == kResolutionChange ? static_cast<int>(rate_hz_) - 1
                                                                         : static_cast<int>(0.2 * rate_hz_) - 1;
        replay_from_ = history_.size() > static_cast<size_t>(5 * rate_hz_)
                           ? history_.size() - static_cast<size_t>(5 * rate_hz_)
                           : 0;
      }
      // Back and forth along the scene's trajectory (0..59, 58..1, 0..): odometry never jumps, as a real
      // camera's does not (tf interpolates between stamps).
      const long n = static_cast<long>(full_.size());
      const long phase = tick % (2 * n - 2);
      int i = static_cast<int>(phase < n ? phase : 2 * n - 2 - phase);
      ros::Time stamp = ros::Time::now();
      if (kind == kOutOfOrder && history_.size() >= 2) {
        // A frame that comes late, as a camera's frame delayed in transit: its content and odometry are those
        // of its stamp (odometry already in tf, so none is sent again; a new pose at an old stamp would
        // contradict the samples around it).
        stamp = history_[history_.size() - 2].first + ros::Duration(0, 1000);
        i = history_[history_.size() - 2].second;
      }
      if (kind == kStampJumpBack && replay_from_ < history_.size()) {
        // The frame sent 5 s earlier, 1 us after its stamp then (its odom -> camera is still in tf's 10 s
        // buffer, so the node can use it; a new stamp keeps the results apart from the first time's).
        stamp = history_[replay_from_].first + ros::Duration(0, 1000);
        i = history_[replay_from_].second;
        ++replay_from_;
      }
      if (kind == kGood) history_.emplace_back(stamp, i);
      publishFrame(i, kind, stamp);
      std::this_thread::sleep_until(t0_ + std::chrono::duration_cast<Clock::duration>(
                                              std::chrono::duration<double>((tick + 1) * period)));
    }
    // Results of the last frames, then the verdict.
    std::this_thread::sleep_for(std::chrono::seconds(2));
    done_ = true;
    rss.join();
    return finish();
  }

 private:
  void publishFrame(int i, Kind kind, const ros::Time& stamp) {
    const Messages& base = kind == kResolutionChange ? half_[i] : full_[i];
    auto color = boost::make_shared<sensor_msgs::Image>(base.color);
    auto depth = boost::make_shared<sensor_msgs::Image>(base.depth);
    auto info = boost::make_shared<sensor_msgs::CameraInfo>(base.info);
    color->header.stamp = depth->header.stamp = info->header.stamp = stamp;
    switch (kind) {
      case kWrongEncoding: color->encoding = "bgr16"; break;
      case kTruncated: color->data.resize(color->data.size() / 2); break;
      case kZeroDepth:
        depth->encoding = "16UC1";
        depth->step = depth->width * 2;
        depth->data.assign(static_cast<size_t>(depth->step) * depth->height, 0);
        break;
      case kNanDepth: {
        depth->encoding = "32FC1";
        depth->step = depth->width * 4;
        const float nan = std::nanf("");
        depth->data.resize(static_cast<size_t>(depth->step) * depth->height);
        for (size_t k = 0; k + 4 <= depth->data.size(); k += 4) std::memcpy(&depth->data[k], &nan, 4);
        break;
      }
      case kSizeMismatch: *depth = half_[i].depth; depth->header.stamp = stamp; break;
      case kInfoMismatch: info->width *= 2; info->height *= 2; break;
      default: break;
    }
    const bool withheld = odom_ && kind != kStampJumpBack && kind != kOutOfOrder && !publishOdom(i, stamp);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      Sent& entry = sent_[stamp.toNSec()];
      entry.kind = kind;
      entry.frame = i;
      entry.odom_withheld = withheld;
      ++sent_count_[kind];
    }
    color_pub_.publish(color);
    info_pub_.publish(info);
    depth_pub_.publish(depth);
  }

  // odom -> camera at the image stamp. Failure injection, every 20 s: 2 s without it (odometry down), 2 s
  // with it 0.3 s late (after the node's tf_lookup_timeout of 0.1 s), 2 s with it 50 ms late (in time).
  bool publishOdom(int i, const ros::Time& stamp) {
    const double phase = std::fmod(secondsSince(t0_), 20.0);
    geometry_msgs::TransformStamped t;
    t.header.stamp = stamp;
    t.header.frame_id = "odom";
    t.child_frame_id = kCameraFrame;
    t.transform = btrf::ros::transformToMsg(map_from_odom_.inverse() * poses_[i]);
    if (phase >= 10.0 && phase < 12.0) {
      std::lock_guard<std::mutex> lock(mutex_);
      ++odom_withheld_;
      return false;
    }
    double delay = 0.0;
    if (phase >= 14.0 && phase < 16.0) delay = 0.3;
    if (phase >= 17.0 && phase < 19.0) delay = 0.05;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      odom_arrival_[stamp.toNSec()] = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                          std::chrono::duration<double>(delay));
    }
    if (delay == 0.0) {
      tf_broadcaster_.sendTransform(t);
      return true;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++odom_late_;
    }
    std::thread([this, t, delay] {
      std::this_thread::sleep_for(std::chrono::duration<double>(delay));
      std::lock_guard<std::mutex> lock(late_mutex_);
      tf_broadcaster_.sendTransform(t);
    }).detach();
    return true;
  }

  void onResult(const RelocalizationResult::ConstPtr& r) {
    std::lock_guard<std::mutex> lock(mutex_);
    last_result_ = Clock::now();
    ++results_;
    frames_dropped_node_ = std::max<uint64_t>(frames_dropped_node_, r->frames_dropped);
    const auto found = sent_.find(r->header.stamp.toNSec());
    if (found == sent_.end()) {
      ++results_unmatched_;
      return;
    }
    Sent& s = found->second;
    if (!answered_.insert(found->first).second) {
      ++results_repeated_;  // ~relocalize on the last frame publishes its result again: expected
      return;
    }
    ++processed_[s.kind];
    if (r->success) {
      ++succeeded_[s.kind];
      s.has_pose = true;
      s.map_from_camera = btrf::ros::poseFromMsg(r->pose.pose);
      if (mustFail(s.kind)) fail(std::string("a ") + kKindNames[s.kind] + " frame gave a pose");
      const btrf::PoseError e =
          btrf::poseError(btrf::ros::poseFromMsg(r->pose.pose).matrix(), poses_[s.frame].matrix());
      if (s.kind == kGood && e.translation_m <= 0.05 && e.rotation_deg <= 5.0) {
        ++good_within_5cm_;
        good_ratios_.push_back(100.0 * r->inlier_ratio);
      }
      if (s.kind == kGood) translation_errors_.push_back(e.translation_m);
      if (e.translation_m > 0.25 || e.rotation_deg > 10.0) {
        ++pose_outliers_;
        ++outliers_[s.kind];
        outlier_ratios_.push_back(100.0 * r->inlier_ratio);
      }
    } else {
      if (r->failure_reason.empty()) fail(std::string("a failed ") + kKindNames[s.kind] + " frame without a reason");
      std::string reason = r->failure_reason.substr(0, 70);
      for (char& c : reason)
        if (std::isdigit(static_cast<unsigned char>(c))) c = '#';
      ++reasons_[std::string(kKindNames[s.kind]) + ": " + reason];
    }
    if (s.kind == kGood || s.kind == kResolutionChange) latencies_.push_back(r->latency_ms);
  }

  void onTf(const tf2_msgs::TFMessage::ConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const geometry_msgs::TransformStamped& t : msg->transforms)
      if (t.header.frame_id == "map" && t.child_frame_id == "odom") map_odom_.push_back({t, Clock::now()});
  }

  // Every map -> odom the node published for a frame must be that frame's pose composed with the odometry
  // at its stamp: map_from_odom = map_from_camera * (odom_from_camera)^-1. One built from a missing, late or
  // other frame's odometry would differ (the true map -> odom is 1 m and 30 deg from the identity). None may
  // exist for a frame whose odometry was withheld. Also counted: how far each is from the true map -> odom
  // (the relocalization error itself).
  // True when, at `when`, the odometry samples that had arrived did not include one at `stamp` and those around
  // it were more than 50 ms apart (a hole, or samples still to come): tf2 then interpolates across the gap.
  bool odomGapAt(uint64_t stamp, Clock::time_point when) const {
    uint64_t before = 0, after = std::numeric_limits<uint64_t>::max();
    for (auto it = odom_arrival_.lower_bound(stamp > 2000000000ULL ? stamp - 2000000000ULL : 0);
         it != odom_arrival_.end() && it->first <= stamp + 2000000000ULL; ++it) {
      if (it->second > when) continue;  // not arrived yet
      if (it->first + 2000 >= stamp && it->first <= stamp + 2000) return false;  // a sample at the stamp
      if (it->first < stamp) before = it->first;
      if (it->first > stamp && it->first < after) after = it->first;
    }
    return before == 0 || after == std::numeric_limits<uint64_t>::max() || after - before > 50000000ULL;
  }

  void checkTf() {
    for (const auto& [t, received] : map_odom_) {
      // The node stamps map -> odom with the image stamp + transform_tolerance (0.1 s); its timer re-sends
      // the last one with later stamps (copies: not counted again).
      const auto frame = sent_.find((t.header.stamp - ros::Duration(0.1)).toNSec());
      if (frame == sent_.end()) continue;
      ++tf_map_odom_;
      const Sent& f = frame->second;
      const btrf::Pose published = btrf::ros::transformFromMsg(t.transform);
      const btrf::PoseError truth = btrf::poseError(published.matrix(), map_from_odom_.matrix());
      if (truth.translation_m > 0.25 || truth.rotation_deg > 10.0) ++tf_far_from_truth_;
      if (!f.has_pose) continue;  // its result was not seen (the node restarting)
      const btrf::Pose expected = f.map_from_camera * (map_from_odom_.inverse() * poses_[f.frame]).inverse();
      const btrf::PoseError e = btrf::poseError(published.matrix(), expected.matrix());
      // tf2 interpolates odom -> camera between the samples around the stamp, however far apart: a frame of
      // an odometry hole's end processed once odometry is back, a frame whose odometry is late (or, looped,
      // lay in a hole) would get that. The node refuses lookups across samples further apart than its
      // max_odom_gap (0.05 s in soak.launch, odometry at 30 Hz): any such transform fails the run.
      const uint64_t image_stamp = frame->first;
      if (e.translation_m > 0.002 || e.rotation_deg > 0.05 ? f.odom_withheld || odomGapAt(image_stamp, received)
                                                           : f.odom_withheld) {
        ++tf_interpolated_;
        tf_interpolated_worst_m_ = std::max(tf_interpolated_worst_m_, e.translation_m);
        tf_interpolated_worst_deg_ = std::max(tf_interpolated_worst_deg_, e.rotation_deg);
        continue;
      }
      if (e.translation_m > 0.002 || e.rotation_deg > 0.05) {
        ++tf_bad_;
        worst_tf_m_ = std::max(worst_tf_m_, e.translation_m);
        ROS_WARN("soak: map -> odom of a %s frame is %.3f m / %.2f deg from its pose and odometry",
                 kKindNames[f.kind], e.translation_m, e.rotation_deg);
      }
    }
  }

  void restartManager() {
    const pid_t pid = pid_;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      rss_before_restart_kb_ = rss_last_kb_;
      rss_end_kb_ = rss_last_kb_;
      restart_t_ = secondsSince(t0_);
    }
    ROS_WARN("soak: killing the relocalizer's process %d (SIGKILL): roslaunch must respawn it", pid);
    ros::param::set("/soak/restart_wall_s", ros::WallTime::now().toSec());  // for the service harness
    ::kill(pid, SIGKILL);
    restarting_ = true;
  }

  void sampleMemory() {
    const double warmup = std::min(30.0, 0.2 * duration_s_);
    while (!done_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      const double t = secondsSince(t0_);
      if (restarting_) {
        const pid_t pid = findProcess(process_);
        std::lock_guard<std::mutex> lock(mutex_);
        if (pid > 0 && pid != pid_ && last_result_ > t0_ + std::chrono::duration_cast<Clock::duration>(
                                                                std::chrono::duration<double>(restart_t_))) {
          pid_ = pid;
          recovered_s_ = t - restart_t_;
          restarting_ = false;
          ROS_INFO("soak: relocalizer back as process %d after %.1f s", pid, recovered_s_);
        } else if (t - restart_t_ > 60.0 && recovered_s_ < 0.0) {
          recovered_s_ = -2.0;  // never
        }
        continue;
      }
      const long kb = residentKb(pid_);
      std::lock_guard<std::mutex> lock(mutex_);
      if (kb < 0) {
        if (!restart_t_) crashed_ = true;
        continue;
      }
      rss_last_kb_ = kb;
      if (restart_t_ == 0.0) {
        if (t >= warmup && rss_start_kb_ < 0) rss_start_kb_ = kb;
        rss_end_kb_ = kb;
        rss_peak_kb_ = std::max(rss_peak_kb_, kb);
        if (static_cast<long>(t) / 60 > static_cast<long>(rss_trace_.size()) - 1 || rss_trace_.empty())
          rss_trace_.push_back(kb);
      }
      // Deadlock watchdog: results must keep coming while frames are sent (outside the restart).
      const double gap = std::chrono::duration<double>(Clock::now() - std::max(last_result_, t0_)).count();
      max_gap_s_ = std::max(max_gap_s_, restart_t_ > 0.0 && t - restart_t_ < 60.0 ? 0.0 : gap);
    }
  }

  void fail(const std::string& why) {
    if (failures_.size() < 20) failures_.push_back(why);
  }

  int finish() {
    std::lock_guard<std::mutex> lock(mutex_);
    checkTf();
    long sent = 0, processed = 0, must_fail_sent = 0, must_fail_processed = 0;
    for (int k = 0; k < kKindCount; ++k) {
      sent += sent_count_[k];
      processed += processed_[k];
      if (mustFail(static_cast<Kind>(k))) {
        must_fail_sent += sent_count_[k];
        must_fail_processed += processed_[k];
      }
    }
    if (crashed_) fail("the relocalizer's process died");
    if (max_gap_s_ > 5.0) fail("no result for " + std::to_string(max_gap_s_) + " s while frames were sent (deadlock?)");
    if (processed_[kGood] < sent_count_[kGood] / 10) fail("fewer than 10 % of the good frames were processed");
    if (processed_[kGood] > 0 && succeeded_[kGood] < processed_[kGood] / 2)
      fail("fewer than half of the processed good frames gave a pose");
    if (tf_bad_ > 0) fail(std::to_string(tf_bad_) + " map -> odom transforms disagree with their frame's pose and odometry");
    if (tf_interpolated_ > 0)
      fail(std::to_string(tf_interpolated_) +
           " map -> odom transforms were built from odometry interpolated across a gap or withheld (max_odom_gap)");
    if (odom_ && tf_map_odom_ == 0) fail("no map -> odom transform was published");
    if (restart_at_s_ > 0.0 && recovered_s_ < 0.0) fail("the relocalizer did not come back after the restart");
    double growth = 0.0;
    if (rss_start_kb_ > 0) growth = 100.0 * (rss_end_kb_ - rss_start_kb_) / rss_start_kb_;
    if (rss_start_kb_ <= 0) fail("no memory sample after the warm-up");
    if (growth > max_rss_growth_pct_) fail("resident memory grew by " + std::to_string(growth) + " %");
    std::ostringstream j;
    j << std::fixed;
    j.precision(2);
    j << "{\n  \"ok\": " << (failures_.empty() ? "true" : "false") << ",\n  \"failures\": [";
    for (size_t k = 0; k < failures_.size(); ++k) j << (k ? ", " : "") << '"' << jsonEscape(failures_[k]) << '"';
    j << "],\n  \"duration_s\": " << duration_s_ << ",\n  \"rate_hz\": " << rate_hz_
      << ",\n  \"frames_sent\": " << sent << ",\n  \"frames_processed\": " << processed
      << ",\n  \"frames_without_result\": " << sent - processed
      << ",\n  \"frames_dropped_node\": " << frames_dropped_node_
      << ",\n  \"corrupted_sent\": " << must_fail_sent << ",\n  \"corrupted_rejected\": " << must_fail_processed
      << ",\n  \"results_unmatched\": " << results_unmatched_
      << ",\n  \"results_repeated_by_service\": " << results_repeated_ << ",\n  \"per_kind\": {";
    for (int k = 0; k < kKindCount; ++k)
      j << (k ? ", " : "") << "\n    \"" << kKindNames[k] << "\": {\"sent\": " << sent_count_[k]
        << ", \"processed\": " << processed_[k] << ", \"with_pose\": " << succeeded_[k]
        << ", \"over_25cm_10deg\": " << outliers_[k] << "}";
    j << "\n  },\n  \"good_within_5cm_5deg\": " << good_within_5cm_
      << ",\n  \"poses_off_by_over_25cm_10deg\": " << pose_outliers_
      << ",\n  \"outlier_inlier_pct_median\": " << percentile(outlier_ratios_, 50)
      << ",\n  \"outlier_inlier_pct_max\": " << percentile(outlier_ratios_, 100)
      << ",\n  \"good_inlier_pct_p1\": " << percentile(good_ratios_, 1)
      << ",\n  \"good_inlier_pct_min\": " << percentile(good_ratios_, 0)
      << ",\n  \"good_translation_error_m_median\": " << percentile(translation_errors_, 50)
      << ",\n  \"latency_ms_median\": " << percentile(latencies_, 50)
      << ",\n  \"latency_ms_p99\": " << percentile(latencies_, 99)
      << ",\n  \"latency_ms_max\": " << percentile(latencies_, 100) << ",\n  \"rss_kb_start\": " << rss_start_kb_
      << ",\n  \"rss_kb_end\": " << rss_end_kb_ << ",\n  \"rss_kb_peak\": " << rss_peak_kb_
      << ",\n  \"rss_growth_pct\": " << growth << ",\n  \"rss_kb_per_minute\": [";
    for (size_t k = 0; k < rss_trace_.size(); ++k) j << (k ? ", " : "") << rss_trace_[k];
    j << "],\n  \"max_result_gap_s\": " << max_gap_s_ << ",\n  \"tf_map_odom\": " << tf_map_odom_
      << ",\n  \"tf_map_odom_bad\": " << tf_bad_ << ",\n  \"tf_map_odom_worst_m\": " << worst_tf_m_
      << ",\n  \"tf_map_odom_far_from_truth\": " << tf_far_from_truth_
      << ",\n  \"tf_map_odom_across_odom_gap\": " << tf_interpolated_
      << ",\n  \"tf_map_odom_across_odom_gap_worst_m\": " << tf_interpolated_worst_m_
      << ",\n  \"tf_map_odom_across_odom_gap_worst_deg\": " << tf_interpolated_worst_deg_ << ",\n  \"odom_withheld\": " << odom_withheld_
      << ",\n  \"odom_late\": " << odom_late_ << ",\n  \"restart_at_s\": " << restart_t_
      << ",\n  \"recovered_after_s\": " << recovered_s_ << ",\n  \"rejection_reasons\": {";
    size_t k = 0;
    for (const auto& [reason, count] : reasons_)
      j << (k++ ? ", " : "") << "\n    \"" << jsonEscape(reason) << "\": " << count;
    j << "\n  }\n}\n";
    std::ofstream(summary_path_) << j.str();
    ROS_INFO("soak stream summary (%s):\n%s", summary_path_.c_str(), j.str().c_str());
    return failures_.empty() ? 0 : 1;
  }

  ros::NodeHandle nh_, pnh_;
  double duration_s_ = 600, rate_hz_ = 30, corrupt_every_s_ = 3, restart_at_s_ = -1, max_rss_growth_pct_ = 10;
  std::string process_, summary_path_;
  bool odom_ = true;
  btrf::Pose map_from_odom_;
  std::vector<btrf::Pose> poses_;
  std::vector<Messages> full_, half_;
  std::vector<std::pair<ros::Time, int>> history_;  // good frames sent: stamp, scene frame
  size_t replay_from_ = 0;
  ros::Publisher color_pub_, info_pub_, depth_pub_;
  ros::Subscriber result_sub_, tf_sub_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  std::mutex late_mutex_;

  std::mutex mutex_;  // everything below
  Clock::time_point t0_ = Clock::now(), last_result_;
  pid_t pid_ = -1;
  std::atomic<bool> done_{false}, restarting_{false};
  std::map<uint64_t, Sent> sent_;
  std::set<uint64_t> answered_;
  long sent_count_[kKindCount] = {}, processed_[kKindCount] = {}, succeeded_[kKindCount] = {},
       outliers_[kKindCount] = {};
  long results_ = 0, results_unmatched_ = 0, results_repeated_ = 0, good_within_5cm_ = 0;
  uint64_t frames_dropped_node_ = 0;
  std::map<std::string, long> reasons_;
  std::vector<double> latencies_, translation_errors_, good_ratios_, outlier_ratios_;
  long rss_start_kb_ = -1, rss_end_kb_ = -1, rss_peak_kb_ = -1, rss_last_kb_ = -1, rss_before_restart_kb_ = -1;
  std::vector<long> rss_trace_;
  double max_gap_s_ = 0, restart_t_ = 0, recovered_s_ = -1;
  bool crashed_ = false;
  long tf_far_from_truth_ = 0, pose_outliers_ = 0, tf_interpolated_ = 0;
  double tf_interpolated_worst_m_ = 0, tf_interpolated_worst_deg_ = 0;
  std::vector<std::pair<geometry_msgs::TransformStamped, Clock::time_point>> map_odom_;  // with arrival
  std::map<uint64_t, Clock::time_point> odom_arrival_;  // odom -> camera samples: stamp, arrival
  long tf_map_odom_ = 0, tf_bad_ = 0, odom_withheld_ = 0, odom_late_ = 0;
  double worst_tf_m_ = 0;
  std::vector<std::string> failures_;
};

// ------------------------------------------------------------------ service role

class Service {
 public:
  Service() : pnh_("~") {
    pnh_.param("duration_s", duration_s_, 600.0);
    pnh_.param("model", model_, std::string());
    pnh_.param("scratch", scratch_, std::string("/tmp"));
    pnh_.param("load_model_every_s", load_every_s_, 15.0);
    pnh_.param("summary", summary_path_, std::string("soak_service.json"));
  }

  int run() {
    std::ifstream in(model_, std::ios::binary);
    model_bytes_.assign(std::istreambuf_iterator<char>(in), {});
    if (model_bytes_.size() < 64) return finishWith("cannot read ~model " + model_);
    swap_path_ = scratch_ + "/soak_swap_model.btrf";
    writeAtomically(model_bytes_);
    if (!ros::service::waitForService("/relocalizer/relocalize", ros::Duration(60.0)))
      return finishWith("~relocalize never appeared");
    const Clock::time_point t0 = Clock::now();
    double next_load = load_every_s_;
    while (ros::ok() && secondsSince(t0) < duration_s_ - 3.0) {
      if (secondsSince(t0) >= next_load) {
        next_load += load_every_s_;
        injectTruncatedModel();
        continue;
      }
      relocalizeOnce(false);
    }
    // The original model back in place (the node keeps using what it loaded last).
    btrf_relocalization::LoadModel load;
    load.request.path = model_;
    ros::service::call("/relocalizer/load_model", load);
    return finishWith("");
  }

 private:
  // One ~relocalize call; returns its success. A call that does not return within its timeout plus 10 s
  // counts as hung.
  bool relocalizeOnce(bool after_failed_load) {
    btrf_relocalization::Relocalize call;
    call.request.timeout_s = 1.0;
    const Clock::time_point t = Clock::now();
    const double wall0 = ros::WallTime::now().toSec();
    const bool answered = ros::service::call("/relocalizer/relocalize", call);
    const double s = secondsSince(t);
    double restart_wall = -1e9;
    ros::param::getCached("/soak/restart_wall_s", restart_wall);
    if (std::abs(wall0 - restart_wall) < 30.0) {
      // A call to the process that the stream harness killed: it fails or waits for the TCP timeout.
      ++during_restart_;
      max_call_during_restart_s_ = std::max(max_call_during_restart_s_, s);
      if (!answered) return false;
    } else {
      max_call_s_ = std::max(max_call_s_, s);
      if (s > 11.0) ++hung_;
    }
    if (!answered) {
      ++unavailable_;  // the node restarting
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      return false;
    }
    ++calls_;
    call_ms_.push_back(1000.0 * s);
    last_message_ = call.response.message;
    if (call.response.success) {
      ++with_pose_;
      if (after_failed_load) ++pose_after_failed_load_;
    } else {
      std::string reason = call.response.message.substr(0, 60);
      for (char& c : reason)
        if (std::isdigit(static_cast<unsigned char>(c))) c = '#';
      ++reasons_[reason];
    }
    return call.response.success;
  }

  void writeAtomically(const std::vector<char>& bytes) {
    const std::string tmp = swap_path_ + ".tmp";
    std::ofstream(tmp, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    std::rename(tmp.c_str(), swap_path_.c_str());
  }

  bool loadModel(const std::string& path, std::string* message) {
    btrf_relocalization::LoadModel load;
    load.request.path = path;
    if (!ros::service::call("/relocalizer/load_model", load)) {
      *message = "~load_model unavailable";
      ++unavailable_;
      return false;
    }
    *message = load.response.message;
    return load.response.success;
  }

  // The model file replaced by a truncated copy during ~load_model: (1) the file truncated in place, then
  // loaded: rejected, the old model stays; (2) a writer truncating and restoring it while ~load_model
  // runs: either outcome, never a crash or a half-loaded model; (3) the good file back: loaded.
  void injectTruncatedModel() {
    std::string message;
    ++injections_;
    {
      std::vector<char> cut(model_bytes_.begin(), model_bytes_.begin() + model_bytes_.size() / 2);
      std::ofstream(swap_path_, std::ios::binary | std::ios::trunc)
          .write(cut.data(), static_cast<std::streamsize>(cut.size()));
    }
    if (loadModel(swap_path_, &message)) {
      fail("a truncated model was accepted: " + message);
    } else if (message.find("still using") == std::string::npos && message != "~load_model unavailable") {
      fail("a rejected model did not keep the old one: " + message);
    } else {
      ++truncated_rejected_;
    }
    if (!relocalizeOnce(true)) ++no_pose_after_failed_load_;
    if (last_message_.rfind("no model loaded", 0) == 0) fail("no model after a rejected ~load_model: " + last_message_);
    std::atomic<bool> stop{false};
    std::thread writer([&] {
      bool cut = true;
      while (!stop) {
        std::ofstream out(swap_path_, std::ios::binary | std::ios::trunc);
        out.write(model_bytes_.data(), static_cast<std::streamsize>(cut ? model_bytes_.size() / 3 : model_bytes_.size()));
        out.close();
        cut = !cut;
        std::this_thread::sleep_for(std::chrono::milliseconds(3));
      }
    });
    for (int k = 0; k < 5; ++k) (loadModel(swap_path_, &message) ? race_loaded_ : race_rejected_)++;
    stop = true;
    writer.join();
    writeAtomically(model_bytes_);
    if (loadModel(swap_path_, &message)) {
      ++restored_;
    } else if (message != "~load_model unavailable") {
      fail("the good model was rejected: " + message);
    }
  }

  void fail(const std::string& why) {
    if (failures_.size() < 20) failures_.push_back(why);
  }

  int finishWith(const std::string& error) {
    if (!error.empty()) fail(error);
    if (hung_ > 0) fail(std::to_string(hung_) + " ~relocalize calls hung (more than 11 s)");
    if (calls_ == 0) fail("no ~relocalize call was answered");
    if (calls_ > 0 && with_pose_ == 0) fail("no ~relocalize call gave a pose");

    std::vector<double> ms = call_ms_;
    std::sort(ms.begin(), ms.end());
    std::ostringstream j;
    j << std::fixed;
    j.precision(2);
    j << "{\n  \"ok\": " << (failures_.empty() ? "true" : "false") << ",\n  \"failures\": [";
    for (size_t k = 0; k < failures_.size(); ++k) j << (k ? ", " : "") << '"' << jsonEscape(failures_[k]) << '"';
    j << "],\n  \"relocalize_calls\": " << calls_ << ",\n  \"relocalize_with_pose\": " << with_pose_
      << ",\n  \"relocalize_unavailable\": " << unavailable_ << ",\n  \"relocalize_hung\": " << hung_
      << ",\n  \"call_ms_median\": " << percentile(ms, 50) << ",\n  \"call_ms_p99\": " << percentile(ms, 99)
      << ",\n  \"call_s_max\": " << max_call_s_ << ",\n  \"calls_during_restart\": " << during_restart_
      << ",\n  \"call_s_max_during_restart\": " << max_call_during_restart_s_ << ",\n  \"load_model_injections\": " << injections_
      << ",\n  \"truncated_model_rejected\": " << truncated_rejected_
      << ",\n  \"pose_right_after_rejected_model\": " << pose_after_failed_load_
      << ",\n  \"no_pose_right_after_rejected_model\": " << no_pose_after_failed_load_
      << ",\n  \"race_loaded\": " << race_loaded_ << ",\n  \"race_rejected\": " << race_rejected_
      << ",\n  \"good_model_restored\": " << restored_ << ",\n  \"failure_reasons\": {";
    size_t k = 0;
    for (const auto& [reason, count] : reasons_)
      j << (k++ ? ", " : "") << "\n    \"" << jsonEscape(reason) << "\": " << count;
    j << "\n  }\n}\n";
    std::ofstream(summary_path_) << j.str();
    ROS_INFO("soak service summary (%s):\n%s", summary_path_.c_str(), j.str().c_str());
    return failures_.empty() ? 0 : 1;
  }

  ros::NodeHandle nh_, pnh_;
  double duration_s_ = 600, load_every_s_ = 15, max_call_s_ = 0, max_call_during_restart_s_ = 0;
  long during_restart_ = 0;
  std::string model_, scratch_, summary_path_, swap_path_, last_message_;
  std::vector<char> model_bytes_;
  long calls_ = 0, with_pose_ = 0, unavailable_ = 0, hung_ = 0, injections_ = 0, truncated_rejected_ = 0;
  long pose_after_failed_load_ = 0, no_pose_after_failed_load_ = 0, race_loaded_ = 0, race_rejected_ = 0,
       restored_ = 0;
  std::vector<double> call_ms_;
  std::map<std::string, long> reasons_;
  std::vector<std::string> failures_;
};

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "soak_harness");
  ros::NodeHandle pnh("~");
  std::string role;
  pnh.param("role", role, std::string("stream"));
  ros::AsyncSpinner spinner(2);
  spinner.start();
  int status = 2;
  if (role == "stream") {
    Stream stream;
    status = stream.run();
  } else if (role == "service") {
    Service service;
    status = service.run();
  } else {
    ROS_FATAL("~role must be stream or service, not '%s'", role.c_str());
  }
  spinner.stop();
  ros::shutdown();
  return status;
}
