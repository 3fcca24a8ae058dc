// btrf_evaluate_bag: accuracy and latency of the relocalizer during a bag replay. Matches each
// btrf_relocalization/RelocalizationResult to the ground-truth tf map_gt -> camera_gt at the same stamp (the
// relocalizer stamps its outputs with the image stamp; btrf_dataset_to_bag writes the ground truth at it), and
// reports what btrf_evaluate reports plus latency and frames dropped (ground-truth frames with no result).
// Ground truth of a recording the package did not write: with --gt-image-topic the frames are that topic's
// image stamps and the ground truth is --gt-parent <- --gt-child interpolated at each (BagTf), or the pose of a
// TUM groundtruth.txt (--tum) interpolated at each; frames without one (a gap, before or after) are counted.
//  - offline: --bag REC.bag, a recording holding the results and /tf (ground truth from it, or --ground-truth);
//  - live (--live, a ROS node): waits for the relocalizer's ~ready, subscribes to the results and takes the ground
//    truth from --ground-truth (the bag being played); ends when every frame has a result, or when the bag has
//    ended (the clock reached the last frame, or stopped) and no result came for --idle-timeout seconds, or after
//    --timeout seconds; then writes the outputs.
// Exits 1, naming the cause, when the relocalizer never became ready, the bag never started, or fewer than
// --min-results of the frames got a result (the outputs are written first).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <ros/ros.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Bool.h>
#include <tf2_msgs/TFMessage.h>

#include <btrf_relocalization/RelocalizationResult.h>

#include "btrf/dataset/trajectory.h"
#include "btrf/error.h"
#include "btrf/forest/forest.h"
#include "btrf/geometry/pose.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/ros/conversions.h"
#include "common/cli.h"
#include "common/plot.h"
#include "common/report.h"
#include "ros/bag_reader.h"

namespace {

using btrf::FrameEvaluation;
using btrf_relocalization::RelocalizationResult;

const char* kUsage =
    "usage: btrf_evaluate_bag --bag REC.bag [options]            (offline: results and ground truth recorded)\n"
    "       btrf_evaluate_bag --live --ground-truth BAG [options] (ROS node, during rosbag play)\n"
    "  --bag BAG              recording with the results and the ground-truth /tf\n"
    "  --ground-truth BAG     take the ground truth from this bag instead (the one written by btrf_dataset_to_bag)\n"
    "  --result-topic TOPIC   RelocalizationResult topic (default /relocalizer/result)\n"
    "  --gt-parent FRAME      ground-truth parent frame (default map_gt)\n"
    "  --gt-child FRAME       ground-truth camera frame (default camera_gt)\n"
    "  --gt-image-topic T     the frames are the images on T (in the ground-truth bag), the ground truth\n"
    "                         --gt-parent <- --gt-child interpolated at each image stamp (any recording; without\n"
    "                         it: the tf samples of that pair are the frames, as btrf_dataset_to_bag writes them)\n"
    "  --tum FILE             ground truth from a TUM groundtruth.txt, interpolated at each frame's stamp (the\n"
    "                         images on --gt-image-topic, else the results' stamps)\n"
    "  --gt-max-gap S         no ground truth between samples more than S seconds apart (default 0.25)\n"
    "  --slam-parent F --slam-child F  the SLAM's pose on the bag's tf (e.g. map, camera_rgb_optical_frame):\n"
    "                         frames where it is missing (a gap over --gt-max-gap, before or after it) are the\n"
    "                         lost frames, summarized apart (frames_learned, frames_lost, pct_5cm_5deg_lost,\n"
    "                         pct_2cm_2deg_lost, median_translation_cm_lost): how well a learning node did\n"
    "                         where SLAM could not help\n"
    "  --max-leaves N         N_max of the run, recorded in the JSON (default: the relocalizer's ~max_leaves\n"
    "                         parameter when live, else the default, 16)\n"
    "  --idle-timeout S       live: end S wall seconds after the bag ended (its clock reached the last frame,\n"
    "                         or stopped: the player exited) without a new result (default 3)\n"
    "  --timeout S            live: end after S wall seconds in any case (default 600)\n"
    "  --ready-topic T        live: first wait for the relocalizer's latched std_msgs/Bool T to say true\n"
    "                         (default: the result topic's namespace + /ready, /relocalizer/ready); '' : no wait\n"
    "  --ready-timeout S      live: fail (exit 1) when it is not ready within S wall seconds (default 120)\n"
    "  --start-timeout S      live: fail when the bag's /clock has not started S wall seconds after that (default 60)\n"
    "  --min-results F        fail (exit 1, after writing the outputs) when fewer than this share of the\n"
    "                         ground-truth frames (with --slam-parent: of the lost frames) got a result\n"
    "                         (default 0.5; 0: never)\n"
    "  --json FILE            summary as one JSON object (btrf_evaluate's keys + latency_ms_median,\n"
    "                         latency_ms_p95, frames_dropped, frames_ground_truth)\n"
    "  --csv FILE             per frame (dropped frames included)\n"
    "  --plot FILE.png        trajectory top view (FILE.png) and error over time (FILE_error.png)\n";

using Stamp = uint64_t;  // nanoseconds

struct Inputs {
  std::map<Stamp, Eigen::Matrix4d> ground_truth;
  std::map<Stamp, RelocalizationResult> results;
  int frames_without_ground_truth = 0;  // images on --gt-image-topic with no ground truth at their stamp
  std::set<Stamp> slam_tracked;         // ground-truth frames with a SLAM pose (--slam-parent/--slam-child)
  bool slam = false;                    // the SLAM pair was given
};

// Where the ground truth comes from (see kUsage).
struct GroundTruthSource {
  std::string parent, child;
  std::string image_topic;              // empty: the tf samples parent -> child are the frames
  std::string tum;                      // empty: from tf
  std::string slam_parent, slam_child;  // empty: no lost-frame summary
  double max_gap_s = 0.25;
  bool interpolated() const { return !image_topic.empty() || !tum.empty(); }
};

struct Report {
  std::vector<FrameEvaluation> frames;  // frames with a result, successful or not
  std::vector<double> times_s;          // per frame, from the first ground-truth stamp
  std::vector<double> latencies_ms;
  btrf::EvaluationSummary summary;
  int ground_truth_frames = 0;
  int frames_dropped = 0;
  int results_without_ground_truth = 0;
  int frames_without_ground_truth = 0;
  bool slam = false;
  int frames_learned = 0, frames_lost = 0, lost_dropped = 0;
  btrf::EvaluationSummary lost;  // over the frames without a SLAM pose that have a result
  int max_leaves = btrf::PredictionOptions{}.max_leaves;
  std::vector<double> gt_x, gt_y, est_x, est_y;  // top view, every ground-truth frame / every estimate
  std::vector<std::string> csv_rows;
};

void readGroundTruth(const rosbag::Bag& bag, const std::string& parent, const std::string& child, Inputs* in) {
  rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{"/tf"}));
  for (const rosbag::MessageInstance& m : view) {
    tf2_msgs::TFMessage::ConstPtr tf = m.instantiate<tf2_msgs::TFMessage>();
    if (!tf) continue;
    for (const geometry_msgs::TransformStamped& t : tf->transforms)
      if (t.header.frame_id == parent && t.child_frame_id == child)
        in->ground_truth[t.header.stamp.toNSec()] = btrf::ros::transformFromMsg(t.transform).matrix();
  }
}

// The stamps of the images on a topic (raw or compressed).
std::vector<::ros::Time> imageStamps(const rosbag::Bag& bag, const std::string& topic) {
  std::vector<::ros::Time> stamps;
  rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{topic}));
  for (const rosbag::MessageInstance& m : view) {
    if (auto image = m.instantiate<sensor_msgs::Image>())
      stamps.push_back(image->header.stamp);
    else if (auto compressed = m.instantiate<sensor_msgs::CompressedImage>())
      stamps.push_back(compressed->header.stamp);
  }
  if (stamps.empty()) throw btrf::Error("no image on " + topic + " in " + bag.getFileName());
  return stamps;
}

// The bag's tf, read once on first use (ground truth and the SLAM pair share it).
using LazyBagTf = std::function<const btrf::bag::BagTf&()>;

// Ground truth interpolated at each stamp: from a TUM file, or from the bag's tf.
void interpolateGroundTruth(const LazyBagTf& bag_tf, const GroundTruthSource& source,
                            const std::vector<::ros::Time>& stamps, Inputs* in) {
  btrf::Trajectory tum;
  if (!source.tum.empty()) tum = btrf::readTumTrajectory(source.tum);
  for (const ::ros::Time& stamp : stamps) {
    std::optional<Eigen::Matrix4d> truth;
    if (source.tum.empty()) {
      btrf::bag::BagTf::Status status;
      truth = bag_tf().lookup(source.parent, source.child, stamp, source.max_gap_s, &status);
    } else {
      btrf::Trajectory::Status status;
      truth = tum.at(stamp.toSec(), source.max_gap_s, &status);
    }
    if (truth)
      in->ground_truth[stamp.toNSec()] = *truth;
    else
      ++in->frames_without_ground_truth;
  }
}

// Which ground-truth frames had the SLAM's pose on tf (interpolated, not across a gap).
void markSlamTracked(const LazyBagTf& bag_tf, const GroundTruthSource& source, Inputs* in) {
  const btrf::bag::BagTf& tf = bag_tf();
  in->slam = true;
  for (const auto& entry : in->ground_truth) {
    btrf::bag::BagTf::Status status;
    if (tf.lookup(source.slam_parent, source.slam_child, ::ros::Time().fromNSec(entry.first), source.max_gap_s,
                  &status))
      in->slam_tracked.insert(entry.first);
  }
}

void readResults(const rosbag::Bag& bag, const std::string& topic, Inputs* in) {
  rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{topic}));
  for (const rosbag::MessageInstance& m : view) {
    RelocalizationResult::ConstPtr r = m.instantiate<RelocalizationResult>();
    if (r) in->results[r->header.stamp.toNSec()] = *r;
  }
}

FrameEvaluation evaluateResult(const RelocalizationResult& r, const Eigen::Matrix4d& truth, const std::string& name) {
  FrameEvaluation e;
  e.name = name;
  e.success = r.success;
  e.failure_reason = r.failure_reason;
  e.inliers = r.inliers;
  e.inlier_ratio = r.inlier_ratio;
  e.timings = {r.prepare_ms, r.descriptor_ms, r.forest_ms,   r.ransac_ms,
               r.refine_ms,  r.total_ms,      r.keypoint_ms, r.map_ms};
  e.keypoint_matches = r.keypoint_matches;
  e.map_points = r.map_points;
  e.map_refined = r.map_refined;
  e.map_residual_mm = r.map_residual_mm;
  e.from_keypoints = r.from_keypoints;
  e.translation_cm = e.rotation_deg = std::numeric_limits<double>::infinity();
  e.nees.full = e.nees.position = e.nees.rotation = std::numeric_limits<double>::infinity();
  if (r.success) {
    const btrf::Pose pose = btrf::ros::poseFromMsg(r.pose.pose);
    const btrf::PoseError err = btrf::poseError(pose.matrix(), truth);
    e.translation_cm = err.translation_m * 100.0;
    e.rotation_deg = err.rotation_deg;
    // The published covariance is of the position and the fixed-axes rotation (conversions.h): back to the
    // world side for poseNees.
    btrf::Covariance6d published;
    for (int k = 0; k < 36; ++k) published(k / 6, k % 6) = r.pose.covariance[k];
    e.nees = btrf::poseNees(pose, btrf::worldSideFromPosition(published, pose.translation()), truth);
  }
  return e;
}

std::string csvRow(const std::string& name, double t, const char* status, const FrameEvaluation* e, double latency) {
  char buf[512];
  if (!e) {
    std::snprintf(buf, sizeof(buf), "%s,%.6f,%s,,,,,,,,,\"no result\"", name.c_str(), t, status);
    return buf;
  }
  std::snprintf(buf, sizeof(buf), "%s,%.6f,%s,%g,%g,%d,%g,%g,%g,%g,%g,\"%s\"", name.c_str(), t, status,
                e->translation_cm, e->rotation_deg, e->inliers, e->inlier_ratio, e->timings.total_ms, latency,
                e->nees.full, e->nees.position, e->failure_reason.c_str());
  return buf;
}

Report evaluate(const Inputs& in) {
  Report rep;
  rep.ground_truth_frames = int(in.ground_truth.size());
  rep.frames_without_ground_truth = in.frames_without_ground_truth;
  const Stamp t0 = in.ground_truth.empty() ? 0 : in.ground_truth.begin()->first;
  for (const auto& [stamp, truth] : in.ground_truth) {
    const std::string name =
        std::to_string(stamp / 1000000000) + "." + std::to_string(1000000000 + stamp % 1000000000).substr(1);
    const double t = double(stamp - t0) * 1e-9;
    rep.gt_x.push_back(truth(0, 3));
    rep.gt_y.push_back(truth(1, 3));
    const auto it = in.results.find(stamp);
    if (it == in.results.end()) {
      ++rep.frames_dropped;
      rep.csv_rows.push_back(csvRow(name, t, "dropped", nullptr, 0));
      continue;
    }
    const RelocalizationResult& r = it->second;
    rep.frames.push_back(evaluateResult(r, truth, name));
    rep.times_s.push_back(t);
    rep.latencies_ms.push_back(r.latency_ms);
    if (r.success) {
      rep.est_x.push_back(r.pose.pose.position.x);
      rep.est_y.push_back(r.pose.pose.position.y);
    }
    rep.csv_rows.push_back(csvRow(name, t, r.success ? "ok" : "failed", &rep.frames.back(), r.latency_ms));
  }
  for (const auto& entry : in.results)
    if (!in.ground_truth.count(entry.first)) ++rep.results_without_ground_truth;
  rep.summary = btrf::summarize(rep.frames);
  if (in.slam) {
    rep.slam = true;
    std::vector<FrameEvaluation> lost;
    size_t k = 0;  // rep.frames follows the ground-truth frames that have a result, in stamp order
    for (const auto& [stamp, truth] : in.ground_truth) {
      const bool tracked = in.slam_tracked.count(stamp) > 0;
      (tracked ? rep.frames_learned : rep.frames_lost)++;
      if (!in.results.count(stamp)) {
        if (!tracked) ++rep.lost_dropped;
        continue;
      }
      if (!tracked) lost.push_back(rep.frames[k]);
      ++k;
    }
    rep.lost = btrf::summarize(lost);
  }
  return rep;
}

void printTable(const Report& rep) {
  std::printf("N_max=%d, %d frames with a result, %d ground-truth frames\n", rep.max_leaves, rep.summary.frames,
              rep.ground_truth_frames);
  btrf::report::printSummaryRows(rep.summary);
  std::printf("  latency median          %6.1f ms\n", btrf::median(rep.latencies_ms));
  std::printf("  latency 95th percentile %6.1f ms\n", btrf::percentile(rep.latencies_ms, 95));
  std::printf("  frames dropped          %6d\n", rep.frames_dropped);
  if (rep.slam) {
    std::printf("frames with the SLAM pose (learned from): %d; without (lost): %d, %d of them with a result:\n",
                rep.frames_learned, rep.frames_lost, rep.lost.frames);
    btrf::report::printSummaryRows(rep.lost);
  }
  if (rep.frames_without_ground_truth > 0)
    std::printf("  images without ground truth at their stamp: %d (not evaluated)\n", rep.frames_without_ground_truth);
  if (rep.results_without_ground_truth > 0)
    std::printf("  results without ground truth at their stamp: %d (not evaluated)\n",
                rep.results_without_ground_truth);
}

std::string jsonSummary(const Report& rep) {
  char extra[320];
  std::snprintf(extra, sizeof(extra),
                ", \"latency_ms_median\": %.3f, \"latency_ms_p95\": %.3f, \"frames_dropped\": %d, "
                "\"frames_ground_truth\": %d, \"results_without_ground_truth\": %d, "
                "\"frames_without_ground_truth\": %d}",
                btrf::median(rep.latencies_ms), btrf::percentile(rep.latencies_ms, 95), rep.frames_dropped,
                rep.ground_truth_frames, rep.results_without_ground_truth, rep.frames_without_ground_truth);
  std::string lost;
  if (rep.slam) {
    char buf[400];
    auto finite = [](double v) { return std::isfinite(v) ? v : -1.0; };
    std::snprintf(buf, sizeof(buf),
                  ", \"frames_learned\": %d, \"frames_lost\": %d, \"frames_lost_evaluated\": %d, "
                  "\"pct_5cm_5deg_lost\": %.3f, \"pct_2cm_2deg_lost\": %.3f, \"median_translation_cm_lost\": %.4f, "
                  "\"wrong_accepted_lost\": %d, \"inside_95_pct_lost\": %.3f",
                  rep.frames_learned, rep.frames_lost, rep.lost.frames, rep.lost.pct_5cm_5deg, rep.lost.pct_2cm_2deg,
                  finite(rep.lost.median_translation_cm), rep.lost.wrong_accepted, rep.lost.inside_95_pct);
    lost = buf;
  }
  std::string fields = btrf::report::summaryJsonFields(rep.summary, rep.max_leaves) + lost;
  return "{" + fields + extra;
}

void writeText(const std::string& path, const std::string& text) {
  const std::string partial = path + ".partial";
  {
    std::ofstream out(partial);
    out << text;
    if (!out) throw btrf::Error("cannot write " + path);
  }
  if (std::rename(partial.c_str(), path.c_str()) != 0) throw btrf::Error("cannot write " + path);
}

std::string csvText(const Report& rep) {
  std::string text =
      "frame,time_s,status,translation_cm,rotation_deg,inliers,inlier_ratio,ms_total,latency_ms,"
      "nees,nees_position,failure_reason\n";
  for (const std::string& row : rep.csv_rows) text += row + "\n";
  return text;
}

void bounds(const std::vector<double>& a, const std::vector<double>& b, double* lo, double* hi) {
  *lo = std::numeric_limits<double>::infinity();
  *hi = -*lo;
  for (const auto* v : {&a, &b})
    for (double x : *v)
      if (std::isfinite(x)) *lo = std::min(*lo, x), *hi = std::max(*hi, x);
  if (!(*hi > *lo)) *lo -= 1, *hi += 1;
  const double pad = 0.05 * (*hi - *lo);
  *lo -= pad;
  *hi += pad;
}

void writePlots(const std::string& path, const Report& rep) {
  namespace plot = btrf::plot;
  plot::Axes top{"Trajectory, top view (map x, y)", "x (m)", "y (m)"};
  bounds(rep.gt_x, rep.est_x, &top.x_min, &top.x_max);
  bounds(rep.gt_y, rep.est_y, &top.y_min, &top.y_max);
  plot::writeLinePlot(path, top,
                      {plot::Series{"ground truth", rep.gt_x, rep.gt_y, {40, 160, 40}, false},
                       plot::Series{"estimate", rep.est_x, rep.est_y, {30, 30, 220}, true}});
  std::vector<double> t_cm, r_deg;
  double hi = 1.0;
  for (const FrameEvaluation& f : rep.frames) {
    t_cm.push_back(f.translation_cm);
    r_deg.push_back(f.rotation_deg);
    if (std::isfinite(f.translation_cm)) hi = std::max(hi, f.translation_cm);
    if (std::isfinite(f.rotation_deg)) hi = std::max(hi, f.rotation_deg);
  }
  const double t_max = rep.times_s.empty() ? 1.0 : std::max(1e-3, rep.times_s.back());
  plot::Axes err{"Error over time (frames without pose left out; clamped to the axis)",
                 "time (s)",
                 "error",
                 0,
                 t_max,
                 0,
                 std::min(hi * 1.1, 100.0)};
  std::string error_path = path;
  const size_t dot = error_path.rfind(".png");
  error_path.insert(dot == std::string::npos ? error_path.size() : dot, "_error");
  if (dot == std::string::npos) error_path += ".png";
  plot::writeLinePlot(error_path, err,
                      {plot::Series{"translation (cm)", rep.times_s, t_cm, {200, 80, 20}, true},
                       plot::Series{"rotation (deg)", rep.times_s, r_deg, {30, 30, 220}, true}});
}

void readGroundTruthFrom(const rosbag::Bag& bag, const LazyBagTf& bag_tf, const GroundTruthSource& source, Inputs* in) {
  if (!source.interpolated()) return readGroundTruth(bag, source.parent, source.child, in);
  std::vector<::ros::Time> stamps;
  if (!source.image_topic.empty()) {
    stamps = imageStamps(bag, source.image_topic);
  } else {  // --tum alone: the results' stamps
    if (in->results.empty())
      throw btrf::Error("--tum without --gt-image-topic needs the results in " + bag.getFileName());
    for (const auto& entry : in->results) stamps.push_back(::ros::Time().fromNSec(entry.first));
  }
  interpolateGroundTruth(bag_tf, source, stamps, in);
}

void readBagFile(const std::string& path, const std::string& result_topic, const GroundTruthSource& source,
                 bool ground_truth, bool results, Inputs* in) {
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  if (results) readResults(bag, result_topic, in);
  if (!ground_truth) return;
  std::unique_ptr<btrf::bag::BagTf> tf;
  const LazyBagTf bag_tf = [&]() -> const btrf::bag::BagTf& {
    if (!tf) tf = std::make_unique<btrf::bag::BagTf>(bag);
    return *tf;
  };
  readGroundTruthFrom(bag, bag_tf, source, in);
  if (!source.slam_parent.empty()) markSlamTracked(bag_tf, source, in);
}

// Live mode's waits (kUsage).
struct LiveOptions {
  std::string ready_topic;     // empty: no wait for the relocalizer
  double ready_timeout = 120;  // wall s for ~ready to say true
  double start_timeout = 60;   // wall s, after ready, for the bag's clock to start
  double idle_timeout = 3;     // wall s without a result after the bag ended
  double timeout = 600;        // wall s in all
};

// Waits until the relocalizer's latched ~ready says true; throws btrf::Error after timeout wall seconds.
void waitForReady(const std::string& topic, double timeout) {
  ::ros::NodeHandle nh;
  bool ready = false, heard = false;
  ::ros::Subscriber sub = nh.subscribe<std_msgs::Bool>(topic, 1, [&](const std_msgs::Bool::ConstPtr& m) {
    heard = true;
    ready = m->data;
  });
  const ::ros::WallTime start = ::ros::WallTime::now();
  ::ros::WallRate rate(50);
  while (::ros::ok() && !ready) {
    if ((::ros::WallTime::now() - start).toSec() > timeout) {
      char why[400];
      std::snprintf(why, sizeof why,
                    "the relocalizer did not say it is ready on %s within %.0f s (%s): nothing was evaluated; see "
                    "its log (model loading, a wrong model path)",
                    topic.c_str(), timeout, heard ? "it says false: no model loaded" : "nobody publishes it");
      throw btrf::Error(why);
    }
    ::ros::spinOnce();
    rate.sleep();
  }
  if (!ready) throw btrf::Error("shut down while waiting for " + topic);
  ROS_INFO("btrf_evaluate_bag: the relocalizer is ready (%s) after %.1f s", topic.c_str(),
           (::ros::WallTime::now() - start).toSec());
}

// Live: results from the topic until every frame has one, or the bag has ended (the clock reached the last frame,
// or it stopped: the player exited) and no result came for idle_timeout seconds, or timeout seconds passed. Throws
// btrf::Error when the clock never starts (the bag is not played).
void collectLive(const std::string& topic, const LiveOptions& o, Inputs* in) {
  ::ros::NodeHandle nh;
  if (!o.ready_topic.empty()) waitForReady(o.ready_topic, o.ready_timeout);
  ::ros::WallTime last_result = ::ros::WallTime::now();
  const ::ros::WallTime start = last_result;
  const Stamp last_stamp = in->ground_truth.empty() ? 0 : in->ground_truth.rbegin()->first;
  ::ros::Subscriber sub = nh.subscribe<RelocalizationResult>(topic, 100, [&](const RelocalizationResult::ConstPtr& r) {
    in->results[r->header.stamp.toNSec()] = *r;
    last_result = ::ros::WallTime::now();
  });
  // The player publishes /clock (rosbag play --clock) at 1 kHz while it plays; a clock that stands still this long
  // means that it exited (or was paused).
  const double stall_s = std::max(2.0, o.idle_timeout);
  ::ros::Time clock;
  ::ros::WallTime clock_moved = start, end_reached;
  ::ros::WallRate rate(100);
  while (::ros::ok()) {
    ::ros::spinOnce();
    const ::ros::WallTime now = ::ros::WallTime::now();
    if ((now - start).toSec() > o.timeout) {
      ROS_WARN("btrf_evaluate_bag: --timeout %.0f s reached", o.timeout);
      break;
    }
    if (!in->results.empty() && in->results.rbegin()->first >= last_stamp) break;  // the last frame has a result
    const ::ros::Time t = ::ros::Time::now();
    if (t != clock) {
      clock = t;
      clock_moved = now;
    }
    if (clock.isZero()) {
      if ((now - start).toSec() > o.start_timeout) {
        char why[300];
        std::snprintf(why, sizeof why,
                      "the bag did not start within %.0f s (no /clock; with use_sim_time true, rosbag play --clock "
                      "publishes it): nothing was evaluated",
                      o.start_timeout);
        throw btrf::Error(why);
      }
    } else if (end_reached.isZero()) {
      if (clock.toNSec() >= last_stamp) {
        end_reached = now;
      } else if ((now - clock_moved).toSec() > stall_s) {
        ROS_WARN("btrf_evaluate_bag: the clock stopped %.1f s before the last ground-truth frame (the player "
                 "exited?)",
                 double(last_stamp - clock.toNSec()) * 1e-9);
        end_reached = clock_moved;
      }
    }
    if (!end_reached.isZero() && (now - std::max(end_reached, last_result)).toSec() > o.idle_timeout) break;
    rate.sleep();
  }
  ::ros::spinOnce();
}

// The share of the frames that got a result (the lost frames' when SLAM frames are summarized apart).
double evaluatedShare(const Report& rep, int* got, int* of) {
  if (rep.slam && rep.frames_lost > 0) {
    *of = rep.frames_lost;
    *got = rep.frames_lost - rep.lost_dropped;
  } else {
    *of = rep.ground_truth_frames;
    *got = rep.ground_truth_frames - rep.frames_dropped;
  }
  return *of > 0 ? double(*got) / *of : 0.0;
}

int run(int argc, char** argv) {
  std::vector<std::string> args;
  ::ros::removeROSArgs(argc, argv, args);  // roslaunch adds __name:= and __log:=
  std::vector<char*> clean;
  for (std::string& a : args) clean.push_back(a.data());
  const btrf::cli::Flags flags(
      int(clean.size()), clean.data(),
      {"bag", "live", "ground-truth", "result-topic", "gt-parent", "gt-child", "gt-image-topic", "tum", "gt-max-gap",
       "slam-parent", "slam-child", "max-leaves", "idle-timeout", "timeout", "ready-topic", "ready-timeout",
       "start-timeout", "min-results", "json", "csv", "plot", "help"},
      {"live", "help"});
  if (flags.has("help")) {
    std::printf("%s", kUsage);
    return 0;
  }
  const std::string topic = flags.str("result-topic", "/relocalizer/result");
  GroundTruthSource source;
  source.parent = flags.str("gt-parent", "map_gt");
  source.child = flags.str("gt-child", "camera_gt");
  source.image_topic = flags.str("gt-image-topic", "");
  source.tum = flags.str("tum", "");
  source.max_gap_s = flags.number("gt-max-gap", 0.25);
  source.slam_parent = flags.str("slam-parent", "");
  source.slam_child = flags.str("slam-child", "");
  if (source.slam_parent.empty() != source.slam_child.empty())
    throw btrf::Error("--slam-parent and --slam-child go together");
  if (!(source.max_gap_s > 0.0)) throw btrf::Error("--gt-max-gap must be > 0");
  const std::string what = source.tum.empty() ? source.parent + " -> " + source.child : source.tum;
  const bool live = flags.has("live");
  const double min_results = flags.number("min-results", 0.5);
  if (!(min_results >= 0.0 && min_results <= 1.0)) throw btrf::Error("--min-results must be in [0, 1]");
  Inputs in;
  Report rep;
  rep.max_leaves = flags.integer("max-leaves", btrf::PredictionOptions{}.max_leaves);
  if (live) {
    if (flags.has("bag")) throw btrf::Error("--live takes the results from the topic, not --bag");
    if (!source.tum.empty() && source.image_topic.empty())
      throw btrf::Error("--live --tum needs --gt-image-topic (the frames of the bag being played)");
    readBagFile(flags.required("ground-truth"), topic, source, true, false, &in);
    if (in.ground_truth.empty()) throw btrf::Error(flags.str("ground-truth") + ": no ground truth " + what);
    ::ros::init(argc, argv, "evaluate_bag", ::ros::init_options::AnonymousName);
    if (!flags.has("max-leaves"))
      ::ros::param::param<int>(topic.substr(0, topic.rfind('/')) + "/max_leaves", rep.max_leaves,
                               btrf::PredictionOptions{}.max_leaves);
    LiveOptions live_options;
    live_options.ready_topic = flags.str("ready-topic", topic.substr(0, topic.rfind('/')) + "/ready");
    live_options.ready_timeout = flags.number("ready-timeout", 120.0);
    live_options.start_timeout = flags.number("start-timeout", 60.0);
    live_options.idle_timeout = flags.number("idle-timeout", 3.0);
    live_options.timeout = flags.number("timeout", 600.0);
    collectLive(topic, live_options, &in);
  } else {
    const std::string bag = flags.required("bag");
    const bool own_gt = !flags.has("ground-truth");
    readBagFile(bag, topic, source, own_gt, true, &in);
    if (!own_gt) readBagFile(flags.str("ground-truth"), topic, source, true, false, &in);
    if (in.ground_truth.empty()) throw btrf::Error("no ground truth " + what + (source.tum.empty() ? " in /tf" : ""));
  }
  const int max_leaves = rep.max_leaves;
  rep = evaluate(in);
  rep.max_leaves = max_leaves;
  printTable(rep);
  std::fflush(stdout);
  if (flags.has("csv")) writeText(flags.str("csv"), csvText(rep));
  if (flags.has("plot")) writePlots(flags.str("plot"), rep);
  if (flags.has("json")) writeText(flags.str("json"), jsonSummary(rep) + "\n");
  int got = 0, of = 0;
  if (evaluatedShare(rep, &got, &of) < min_results) {
    char why[400];
    std::snprintf(why, sizeof why,
                  "only %d of %d %sframes got a result (--min-results %.2f): the relocalizer %s; the figures above "
                  "are not an evaluation",
                  got, of, rep.slam && rep.frames_lost > 0 ? "lost " : "", min_results,
                  got == 0 ? "published nothing for them (not running, no model, or the wrong --result-topic?)"
                           : "dropped most of them (too slow for the bag's rate? try rate:=0.5)");
    throw btrf::Error(why);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_evaluate_bag", run, argc, argv);
}
