// Test node of the rostests in test/ros: publishes frames of the synthetic scene (btrf::SyntheticScene, the
// scene the fixture model was trained on) to the relocalizer at /relocalizer and checks its outputs. Each
// .test file picks its tests with --gtest_filter; ~model is the fixture model, ~node the relocalizer_node
// executable.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include <diagnostic_msgs/DiagnosticArray.h>
#include <dynamic_reconfigure/client.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <rosgraph_msgs/Log.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Bool.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>
#include <tf2_ros/transform_listener.h>
#include <boost/make_shared.hpp>

#include <btrf_relocalization/LoadModel.h>
#include <btrf_relocalization/RelocalizationResult.h>
#include <btrf_relocalization/Relocalize.h>
#include <btrf_relocalization/RelocalizerConfig.h>
#include <btrf_relocalization/SaveModel.h>
#include <std_srvs/Trigger.h>

#include "btrf/geometry/pose.h"
#include "btrf/map/map_cloud.h"
#include "btrf/pipeline/model_loader.h"
#include "btrf/pipeline/options_table.h"
#include "btrf/pipeline/rgb_relocalizer.h"
#include "btrf/rgb/rgb_model_file.h"
#include "btrf/ros/conversions.h"
#include "btrf/ros/node_options.h"
#include "btrf/synthetic/synthetic.h"
#include "fixture_scene.h"

namespace {

using btrf_relocalization::RelocalizationResult;
using geometry_msgs::PoseWithCovarianceStamped;

constexpr char kCameraFrame[] = "camera_rgb_optical_frame";
constexpr int kTestFrames[] = {10, 11, 12, 13, 14, 15, 16, 17, 18, 19};  // the first test block, unseen in training

// The scene of the fixture model (test/ros/fixture_scene.h).
const btrf::SyntheticScene& scene() {
  return btrf_test::fixtureScene();
}

const btrf::RgbdFrame& frame(int i) {
  static std::mutex mutex;
  static std::map<int, btrf::RgbdFrame> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(i);
  if (it == cache.end()) it = cache.emplace(i, scene().render(i)).first;
  return it->second;
}

struct Input {
  sensor_msgs::ImagePtr color;
  sensor_msgs::CameraInfoPtr info;
  sensor_msgs::ImagePtr depth;
};

// Colour as bgr8 (or rgb8), rows padded by `padding` bytes; depth as 32FC1 metres or 16UC1 millimetres.
Input makeInput(int i, const ros::Time& stamp, bool millimetres = false, bool rgb = false, int padding = 0,
                const std::string& encoding = "") {
  std_msgs::Header header;
  header.stamp = stamp;
  header.frame_id = kCameraFrame;
  btrf::ros::FrameMessageOptions o;
  o.depth_millimetres = millimetres;
  o.color_encoding = !encoding.empty() ? encoding : rgb ? "rgb8" : "bgr8";
  o.row_padding = padding;
  btrf::ros::FrameMessages m = btrf::ros::frameToMessages(frame(i), header, o);
  Input in;
  in.color = boost::make_shared<sensor_msgs::Image>(std::move(m.color));
  in.depth = boost::make_shared<sensor_msgs::Image>(std::move(m.depth));
  in.info = boost::make_shared<sensor_msgs::CameraInfo>(std::move(m.info));
  return in;
}

btrf::PoseError errorToTruth(const geometry_msgs::Pose& pose, int i) {
  return btrf::poseError(btrf::ros::poseFromMsg(pose).matrix(), frame(i).world_from_camera);
}

class RelocalizerTest : public ::testing::Test {
 protected:
  // false where the relocalizer subscribes to the cameras lazily (on_demand.test: only when asked).
  virtual bool camerasSubscribedAtStart() const { return true; }

  // The spinner's threads may be inside onResult/onPose while the fixture dies: shutdown() waits for a running
  // callback and drops the queued ones, so the vectors below outlive every callback (TSan saw the race).
  ~RelocalizerTest() override {
    result_sub_.shutdown();
    pose_sub_.shutdown();
  }

  void SetUp() override {
    color_pub_ = nh_.advertise<sensor_msgs::Image>("/camera/rgb/image_raw", 5);
    info_pub_ = nh_.advertise<sensor_msgs::CameraInfo>("/camera/rgb/camera_info", 5);
    depth_pub_ = nh_.advertise<sensor_msgs::Image>("/camera/depth_registered/image_raw", 5);
    lost_pub_ = nh_.advertise<std_msgs::Bool>("/tracking_lost", 1);
    result_sub_ = nh_.subscribe("/relocalizer/result", 50, &RelocalizerTest::onResult, this);
    pose_sub_ = nh_.subscribe("/relocalizer/pose", 50, &RelocalizerTest::onPose, this);
    ASSERT_TRUE(ros::service::waitForService("/relocalizer/relocalize", ros::Duration(30.0)));
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(15.0);
    while (((camerasSubscribedAtStart() && !cameraSubscribers(true)) || lost_pub_.getNumSubscribers() == 0 ||
            result_sub_.getNumPublishers() == 0 || pose_sub_.getNumPublishers() == 0) &&
           ros::WallTime::now() < deadline)
      ros::WallDuration(0.05).sleep();
    if (camerasSubscribedAtStart())
      ASSERT_GT(color_pub_.getNumSubscribers(), 0u) << "the relocalizer does not subscribe to the colour topic";
    ASSERT_GT(lost_pub_.getNumSubscribers(), 0u) << "the relocalizer does not subscribe to tracking_lost";
    ASSERT_GT(result_sub_.getNumPublishers(), 0u) << "nobody publishes /relocalizer/result";
  }

  // All three camera topics have a subscriber (on) / none has (!on).
  bool cameraSubscribers(bool on) const {
    const uint32_t c = color_pub_.getNumSubscribers(), i = info_pub_.getNumSubscribers(),
                   d = depth_pub_.getNumSubscribers();
    return on ? c > 0 && i > 0 && d > 0 : c == 0 && i == 0 && d == 0;
  }
  bool waitCameraSubscribers(bool on, double timeout_s) const {
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout_s);
    while (!cameraSubscribers(on) && ros::WallTime::now() < deadline) ros::WallDuration(0.02).sleep();
    return cameraSubscribers(on);
  }

  void publish(const Input& in, bool color = true, bool info = true, bool depth = true) {
    if (color) color_pub_.publish(in.color);
    if (info) info_pub_.publish(in.info);
    if (depth) depth_pub_.publish(in.depth);
  }

  // Publishes frame i stamped now and returns the stamp.
  ros::Time publishFrame(int i, bool millimetres = false) {
    const ros::Time stamp = ros::Time::now();
    publish(makeInput(i, stamp, millimetres, i % 3 == 1, i % 4 == 3 ? 8 : 0));
    return stamp;
  }

  std::optional<RelocalizationResult> waitResult(const ros::Time& stamp, double timeout_s = 20.0) {
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout_s);
    do {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        for (const RelocalizationResult& r : results_)
          if (r.header.stamp == stamp) return r;
      }
      ros::WallDuration(0.01).sleep();
    } while (ros::WallTime::now() < deadline);
    return std::nullopt;
  }

  std::optional<PoseWithCovarianceStamped> poseAt(const ros::Time& stamp) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const PoseWithCovarianceStamped& p : poses_)
      if (p.header.stamp == stamp) return p;
    return std::nullopt;
  }

  size_t resultCount() {
    std::lock_guard<std::mutex> lock(mutex_);
    return results_.size();
  }
  size_t poseCount() {
    std::lock_guard<std::mutex> lock(mutex_);
    return poses_.size();
  }

  btrf_relocalization::Relocalize::Response relocalize(double timeout_s) {
    btrf_relocalization::Relocalize srv;
    srv.request.timeout_s = timeout_s;
    EXPECT_TRUE(ros::service::call("/relocalizer/relocalize", srv));
    return srv.response;
  }

  btrf_relocalization::LoadModel::Response loadModel(const std::string& path) {
    btrf_relocalization::LoadModel srv;
    srv.request.path = path;
    EXPECT_TRUE(ros::service::call("/relocalizer/load_model", srv));
    return srv.response;
  }

  // Expects a successful result for the frame of `stamp`, within 5 cm / 5 deg of frame i's truth.
  void expectAccurate(const RelocalizationResult& r, int i) {
    ASSERT_TRUE(r.success) << "frame " << i << ": " << r.failure_reason;
    const btrf::PoseError e = errorToTruth(r.pose.pose, i);
    EXPECT_LT(e.translation_m, 0.05) << "frame " << i;
    EXPECT_LT(e.rotation_deg, 5.0) << "frame " << i;
    EXPECT_GE(r.inliers, 30);
    for (int k = 0; k < 6; ++k) EXPECT_GT(r.pose.covariance[k * 7], 0.0) << "covariance diagonal " << k;
  }

  ros::NodeHandle nh_;
  ros::Publisher color_pub_, info_pub_, depth_pub_, lost_pub_;
  ros::Subscriber result_sub_, pose_sub_;
  std::mutex mutex_;
  std::vector<RelocalizationResult> results_;
  std::vector<PoseWithCovarianceStamped> poses_;

 private:
  void onResult(const RelocalizationResult& r) {
    std::lock_guard<std::mutex> lock(mutex_);
    results_.push_back(r);
  }
  void onPose(const PoseWithCovarianceStamped& p) {
    std::lock_guard<std::mutex> lock(mutex_);
    poses_.push_back(p);
  }
};

// The test node plays odometry: odom -> camera at `stamp`.
void sendOdomToCamera(tf2_ros::TransformBroadcaster& broadcaster, const btrf::Pose& odom_from_camera,
                      const ros::Time& stamp) {
  geometry_msgs::TransformStamped t;
  t.header.stamp = stamp;
  t.header.frame_id = "odom";
  t.child_frame_id = kCameraFrame;
  t.transform = btrf::ros::transformToMsg(odom_from_camera);
  broadcaster.sendTransform(t);
}

// Publishes `make(stamp)` at `rate_hz` in a thread of its own until destroyed.
class Streamer {
 public:
  Streamer(std::function<void(const ros::Time&)> publish, double rate_hz)
      : thread_([this, publish, rate_hz] {
          while (!stop_) {
            publish(ros::Time::now());
            std::this_thread::sleep_for(std::chrono::duration<double>(1.0 / rate_hz));
          }
        }) {}
  ~Streamer() {
    stop_ = true;
    thread_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

using Continuous = RelocalizerTest;
class OnDemand : public RelocalizerTest {
 protected:
  bool camerasSubscribedAtStart() const override { return false; }  // lazy_subscribe (the default)
};
using BadInput = RelocalizerTest;
using NoModel = RelocalizerTest;
using Odom = RelocalizerTest;
using BaseFrame = RelocalizerTest;
using MaxRate = RelocalizerTest;
using Reconfigure = RelocalizerTest;
using RgbOnly = RelocalizerTest;
using Learn = RelocalizerTest;
using LearnOnDemand = RelocalizerTest;

}  // namespace

TEST_F(Continuous, PosesTfAndServiceMatchTheTruth) {
  tf2_ros::Buffer tf;
  tf2_ros::TransformListener listener(tf);
  ros::WallDuration(1.0).sleep();  // /tf is not latched: connect before the first pose
  for (int i : kTestFrames) {
    const ros::Time stamp = publishFrame(i, i % 2 == 0);
    const std::optional<RelocalizationResult> r = waitResult(stamp);
    ASSERT_TRUE(r) << "no ~result for frame " << i;
    expectAccurate(*r, i);
    EXPECT_EQ(r->header.frame_id, "map");
    EXPECT_EQ(r->child_frame_id, kCameraFrame);
    ros::WallDuration(0.05).sleep();
    const std::optional<PoseWithCovarianceStamped> pose = poseAt(stamp);
    ASSERT_TRUE(pose) << "no ~pose for frame " << i;
    EXPECT_EQ(pose->header.frame_id, "map");
    EXPECT_EQ(pose->pose.pose.position.x, r->pose.pose.position.x);
    // tf: map -> camera at the image stamp is the published pose.
    std::string error;
    ASSERT_TRUE(tf.canTransform("map", kCameraFrame, stamp, ros::Duration(2.0), &error)) << error;
    const geometry_msgs::TransformStamped t = tf.lookupTransform("map", kCameraFrame, stamp);
    const btrf::Pose from_tf = btrf::ros::transformFromMsg(t.transform);
    const btrf::PoseError diff = btrf::poseError(from_tf.matrix(), btrf::ros::poseFromMsg(pose->pose.pose).matrix());
    EXPECT_LT(diff.translation_m, 1e-6);
    EXPECT_LT(diff.rotation_deg, 1e-4);
  }
  // The service on the last (fresh) frame returns the pose published for that frame.
  const ros::Time stamp = publishFrame(12);
  const std::optional<RelocalizationResult> r = waitResult(stamp);
  ASSERT_TRUE(r);
  const auto res = relocalize(2.0);
  ASSERT_TRUE(res.success) << res.message;
  EXPECT_EQ(res.pose.header.stamp, stamp);
  EXPECT_EQ(res.pose.header.frame_id, "map");
  EXPECT_EQ(res.inliers, r->inliers);
  EXPECT_EQ(res.pose.pose.pose.position.x, r->pose.pose.position.x);
  EXPECT_EQ(res.pose.pose.pose.orientation.w, r->pose.pose.orientation.w);
  EXPECT_EQ(res.pose.pose.covariance, r->pose.covariance);
}

// An RGB model: no depth subscription, and every ~result equals what the core's RgbRelocalizer (with the
// node's default knobs) gives for the same colour image, within 5 cm / 5 deg on most frames.
TEST_F(RgbOnly, ColourAloneGivesTheCorePoseAndNoDepthIsSubscribed) {
  const std::string model = ros::param::param<std::string>("~rgb_model", "");
  ASSERT_FALSE(model.empty());
  EXPECT_EQ(depth_pub_.getNumSubscribers(), 0u) << "an RGB model must not subscribe to depth";
  // The node and btrf_evaluate run an RGB model with the same values: the options table's defaults
  // (config/relocalizer.yaml equals them), through the same loader.
  const std::shared_ptr<const btrf::Relocalizer> loaded = btrf::openRelocalizer(model, btrf::PipelineOptions{});
  ASSERT_EQ(loaded->kind(), btrf::ModelKind::kRgb);
  const btrf::Relocalizer& core = *loaded;
  int accurate = 0;
  for (int i : kTestFrames) {
    const ros::Time stamp = ros::Time::now();
    publish(makeInput(i, stamp), true, true, false);  // no depth at all
    const std::optional<RelocalizationResult> r = waitResult(stamp);
    ASSERT_TRUE(r) << "no ~result for frame " << i;
    btrf::RgbdFrame colour_only = frame(i);
    colour_only.depth = cv::Mat();
    const btrf::RelocalizationResult c = core.relocalize(colour_only);
    EXPECT_EQ(r->success, c.success) << "frame " << i << ": " << r->failure_reason << " / " << c.failure_reason;
    EXPECT_EQ(r->inliers, c.inliers) << "frame " << i;
    if (!r->success) continue;
    const btrf::Pose node_pose = btrf::ros::poseFromMsg(r->pose.pose);
    EXPECT_LT((node_pose.matrix() - c.world_from_camera.matrix()).norm(), 1e-6) << "frame " << i;
    for (int k = 0; k < 6; ++k) EXPECT_GT(r->pose.covariance[k * 7], 0.0) << "covariance diagonal " << k;
    const btrf::PoseError e = errorToTruth(r->pose.pose, i);
    accurate += e.translation_m < 0.05 && e.rotation_deg < 5.0;
  }
  // Measured with btrf_evaluate on these frames: 6 of 10 (the synthetic room's repeated tiles are hard).
  EXPECT_GE(accurate, 5);
}

// Driver encodings (bgra8 of the ZED and Azure Kinect, yuv422 of USB cameras) through cv_bridge: bgra8 gives the
// bgr8 result exactly (lossless); yuv422 (chroma shared by pixel pairs, other leaves on some pixels) is as
// accurate against the truth as bgr8, give or take one frame.
TEST_F(Continuous, Bgra8AndYuv422StreamsRelocalizeAsBgr8) {
  std::map<std::string, int> accurate;
  for (int i : {10, 12, 14, 16, 30, 32, 34, 36, 50, 52, 54, 56}) {
    std::map<std::string, RelocalizationResult> by_encoding;
    for (const char* e : {"bgr8", "bgra8", "yuv422"}) {
      const ros::Time stamp = ros::Time::now();
      publish(makeInput(i, stamp, false, false, 0, e));
      const std::optional<RelocalizationResult> r = waitResult(stamp);
      ASSERT_TRUE(r) << "no ~result for frame " << i << " as " << e;
      by_encoding[e] = *r;
      const btrf::PoseError err = errorToTruth(r->pose.pose, i);
      accurate[e] += r->success && err.translation_m < 0.05 && err.rotation_deg < 5.0;
      ros::WallDuration(0.2).sleep();
    }
    const RelocalizationResult& bgr = by_encoding["bgr8"];
    EXPECT_EQ(by_encoding["bgra8"].success, bgr.success)
        << "frame " << i << ": " << by_encoding["bgra8"].failure_reason;
    EXPECT_EQ(by_encoding["bgra8"].inliers, bgr.inliers) << "frame " << i;
    if (bgr.success)
      EXPECT_LT((btrf::ros::poseFromMsg(by_encoding["bgra8"].pose.pose).matrix() -
                 btrf::ros::poseFromMsg(bgr.pose.pose).matrix())
                    .norm(),
                1e-9)
          << "frame " << i;
  }
  EXPECT_GE(accurate["bgr8"], 6) << "the fixture model should place most of these frames";
  EXPECT_EQ(accurate["bgra8"], accurate["bgr8"]);
  EXPECT_GE(accurate["yuv422"], accurate["bgr8"] - 1)
      << "yuv422 " << accurate["yuv422"] << ", bgr8 " << accurate["bgr8"];
}

TEST_F(Continuous, InitialPoseIsAPriorForTheNextRelocalizationOnly) {
  ros::Publisher prior_pub = nh_.advertise<PoseWithCovarianceStamped>("/initialpose", 1);
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(10.0);
  while (prior_pub.getNumSubscribers() == 0 && ros::WallTime::now() < deadline) ros::WallDuration(0.05).sleep();
  ASSERT_GT(prior_pub.getNumSubscribers(), 0u) << "the relocalizer does not subscribe to /initialpose";
  const auto sendPrior = [&](const btrf::Pose& pose) {
    PoseWithCovarianceStamped m;
    m.header.frame_id = "map";
    m.header.stamp = ros::Time::now();
    m.pose.pose = btrf::ros::poseToMsg(pose);
    const double deg = M_PI / 180.0;
    for (int i = 0; i < 3; ++i) {
      m.pose.covariance[i * 7] = 0.1 * 0.1;                // 10 cm
      m.pose.covariance[(i + 3) * 7] = 5 * deg * 5 * deg;  // 5 deg
    }
    prior_pub.publish(m);
    ros::WallDuration(0.3).sleep();
  };
  const btrf::Pose truth = btrf::poseFromMatrix(frame(20).world_from_camera);
  sendPrior(truth);  // where the camera is: the pose agrees
  ros::Time stamp = publishFrame(20);
  std::optional<RelocalizationResult> r = waitResult(stamp);
  ASSERT_TRUE(r);
  expectAccurate(*r, 20);

  btrf::Pose off = truth;  // 1 m away, 10 cm sigma: refused, saying why
  off.translation() += Eigen::Vector3d(1.0, 0.0, 0.0);
  sendPrior(off);
  stamp = publishFrame(20);
  r = waitResult(stamp);
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->success) << "a pose 1 m outside the prior was given";
  EXPECT_NE(r->failure_reason.find("prior"), std::string::npos) << r->failure_reason;

  stamp = publishFrame(20);  // the prior was for one relocalization
  r = waitResult(stamp);
  ASSERT_TRUE(r);
  expectAccurate(*r, 20);
}

TEST_F(Continuous, FramesArrivingWhileBusyAreDroppedNotQueued) {
  // 15 frames at about 500 Hz, prepared beforehand: far faster than a frame is processed (at 100 Hz, 10 ms apart,
  // the fixture's frames, processed in 9.5-11 ms on an idle machine, were at times all processed).
  std::vector<Input> inputs;
  for (int k = 0; k < 15; ++k) inputs.push_back(makeInput(kTestFrames[k % 10], ros::Time(0)));
  std::vector<ros::Time> stamps;
  for (Input& in : inputs) {
    stamps.push_back(ros::Time::now());
    in.color->header.stamp = in.info->header.stamp = in.depth->header.stamp = stamps.back();
    publish(in);
    ros::WallDuration(0.002).sleep();
  }
  const std::optional<RelocalizationResult> last = waitResult(stamps.back());
  ASSERT_TRUE(last) << "the newest frame must always be processed";
  ros::WallDuration(1.0).sleep();
  size_t processed = 0;
  for (const ros::Time& s : stamps) processed += waitResult(s, 0.0) ? 1 : 0;
  EXPECT_GE(processed, 2u);
  EXPECT_LT(processed, stamps.size()) << "at 500 Hz every frame was processed: nothing to drop?";
  EXPECT_GT(last->frames_dropped, 0u);
  // One frame in processing and at most one waiting: the newest waits for at most two processing times.
  EXPECT_LT(last->latency_ms, 2.5 * last->total_ms + 500.0);
  std::printf("latency of the newest frame: %.1f ms (processing %.1f ms), %zu of %zu frames processed\n",
              last->latency_ms, last->total_ms, processed, stamps.size());
}

TEST_F(Continuous, DiagnosticsReportTheModelAndTheRate) {
  std::mutex mutex;
  std::optional<diagnostic_msgs::DiagnosticStatus> status;
  const ros::Subscriber sub = nh_.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 10, [&](const diagnostic_msgs::DiagnosticArray::ConstPtr& msg) {
        for (const diagnostic_msgs::DiagnosticStatus& s : msg->status)
          if (s.name.find("relocalizer") != std::string::npos) {
            std::lock_guard<std::mutex> lock(mutex);
            status = s;
          }
      });
  ASSERT_TRUE(waitResult(publishFrame(11)));
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
  while (ros::WallTime::now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (status) break;
    }
    ros::WallDuration(0.05).sleep();
  }
  std::lock_guard<std::mutex> lock(mutex);
  ASSERT_TRUE(status) << "no relocalizer status on /diagnostics";
  std::map<std::string, std::string> values;
  for (const diagnostic_msgs::KeyValue& kv : status->values) values[kv.key] = kv.value;
  EXPECT_EQ(values["model loaded"], "True");
  EXPECT_TRUE(values.count("processing rate (Hz)"));
  EXPECT_TRUE(values.count("latency median (ms)"));
  EXPECT_TRUE(values.count("success ratio"));
}

TEST_F(Continuous, InlierCloudOfTheSceneWhenSubscribed) {
  std::mutex mutex;
  std::vector<sensor_msgs::PointCloud2> clouds;
  const ros::Subscriber sub = nh_.subscribe<sensor_msgs::PointCloud2>(
      "/relocalizer/inliers", 5, [&](const sensor_msgs::PointCloud2::ConstPtr& msg) {
        std::lock_guard<std::mutex> lock(mutex);
        clouds.push_back(*msg);
      });
  ros::WallDuration(1.0).sleep();
  const ros::Time stamp = publishFrame(14);
  const std::optional<RelocalizationResult> r = waitResult(stamp);
  ASSERT_TRUE(r && r->success);
  ros::WallDuration(0.5).sleep();
  std::lock_guard<std::mutex> lock(mutex);
  ASSERT_EQ(clouds.size(), 1u);
  const sensor_msgs::PointCloud2& cloud = clouds.front();
  EXPECT_EQ(cloud.header.stamp, stamp);
  EXPECT_EQ(cloud.header.frame_id, "map");
  EXPECT_EQ(static_cast<int>(cloud.width * cloud.height), r->inliers);
  // Scene coordinates lie in the room (x in [-3, 3], y in [-2.5, 2.5], z in [0, 3]).
  for (size_t k = 0; k < cloud.width; ++k) {
    float p[3];
    std::memcpy(p, &cloud.data[k * cloud.point_step], sizeof p);
    EXPECT_TRUE(std::abs(p[0]) < 3.2f && std::abs(p[1]) < 2.7f && p[2] > -0.2f && p[2] < 3.2f)
        << p[0] << " " << p[1] << " " << p[2];
  }
}

TEST_F(Continuous, LatencyAt30Hz) {
  // 3 s of frames at 30 Hz: how long from the image stamp to the result, and how many frames are dropped.
  std::vector<Input> inputs;
  for (int k = 0; k < 90; ++k) inputs.push_back(makeInput(kTestFrames[k % 10], ros::Time(0)));
  std::vector<ros::Time> stamps;
  const size_t before = resultCount();
  for (Input& in : inputs) {
    stamps.push_back(ros::Time::now());
    in.color->header.stamp = in.info->header.stamp = in.depth->header.stamp = stamps.back();
    publish(in);
    ros::WallDuration(1.0 / 30.0).sleep();
  }
  ASSERT_TRUE(waitResult(stamps.back()));
  std::vector<double> latency;
  int successes = 0;
  for (const ros::Time& s : stamps) {
    const std::optional<RelocalizationResult> r = waitResult(s, 0.0);
    if (!r) continue;
    latency.push_back(r->latency_ms);
    successes += r->success ? 1 : 0;
  }
  ASSERT_FALSE(latency.empty());
  std::sort(latency.begin(), latency.end());
  const double median = latency[latency.size() / 2];
  const double p95 = latency[std::min(latency.size() - 1, static_cast<size_t>(0.95 * latency.size()))];
  std::printf(
      "30 Hz for 3 s: %zu of %zu frames processed (%d with a pose), %zu dropped or skipped; latency "
      "median %.1f ms, p95 %.1f ms\n",
      latency.size(), stamps.size(), successes, stamps.size() - latency.size(), median, p95);
  EXPECT_EQ(resultCount() - before, latency.size()) << "a result for a frame that was not published";
  EXPECT_GE(successes, static_cast<int>(latency.size()) * 8 / 10);
}

TEST_F(Odom, MapToOdomCorrectsTheDriftWithOneParentPerFrame) {
  // The test plays odometry: odom -> camera is the truth seen through a drift; the relocalizer must publish
  // map -> odom = drift^-1 (map -> camera back on the truth) and never map -> camera.
  tf2_ros::Buffer tf;
  tf2_ros::TransformListener listener(tf);
  tf2_ros::TransformBroadcaster broadcaster;
  ros::WallDuration(1.0).sleep();
  btrf::Pose drift = btrf::Pose::Identity();
  drift.linear() = Eigen::AngleAxisd(8.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  drift.translation() = Eigen::Vector3d(0.4, -0.3, 0.05);
  for (int i : {10, 12, 14, 16, 18}) {
    const ros::Time stamp = ros::Time::now();
    sendOdomToCamera(broadcaster, drift * btrf::poseFromMatrix(frame(i).world_from_camera), stamp);
    ros::WallDuration(0.05).sleep();
    publish(makeInput(i, stamp));
    const std::optional<RelocalizationResult> r = waitResult(stamp);
    ASSERT_TRUE(r);
    expectAccurate(*r, i);
    std::string error;
    ASSERT_TRUE(tf.canTransform("map", "odom", stamp + ros::Duration(0.1), ros::Duration(2.0), &error)) << error;
    const btrf::Pose map_from_odom =
        btrf::ros::transformFromMsg(tf.lookupTransform("map", "odom", stamp + ros::Duration(0.1)).transform);
    const btrf::PoseError e = btrf::poseError(map_from_odom.matrix(), drift.inverse().matrix());
    EXPECT_LT(e.translation_m, 0.05) << "frame " << i;
    EXPECT_LT(e.rotation_deg, 5.0) << "frame " << i;
    std::string parent;
    ASSERT_TRUE(tf._getParent("odom", ros::Time(), parent));
    EXPECT_EQ(parent, "map");
    ASSERT_TRUE(tf._getParent(kCameraFrame, ros::Time(), parent));
    EXPECT_EQ(parent, "odom") << "the camera got a second parent";
  }
  // Without new frames map -> odom is re-sent (future-dated), so it stays valid now.
  ros::WallDuration(1.0).sleep();
  std::string error;
  EXPECT_TRUE(tf.canTransform("map", "odom", ros::Time::now(), ros::Duration(0.5), &error)) << error;
}

TEST_F(Odom, GateHoldsMapToOdomAgainstOneWrongPoseAndFollowsAKidnapping) {
  // Odometry is the truth seen through a drift. One frame of another part of the scene stamped into the stream is
  // relocalized correctly, but it disagrees with odometry: map -> odom must not move. Then the camera is carried
  // off (kidnapped) while odometry goes on: after confirm_frames (3) consistent poses map -> odom jumps.
  tf2_ros::Buffer tf;
  tf2_ros::TransformListener listener(tf);
  tf2_ros::TransformBroadcaster broadcaster;
  ros::WallDuration(1.0).sleep();
  btrf::Pose drift = btrf::Pose::Identity();
  drift.linear() = Eigen::AngleAxisd(5.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  drift.translation() = Eigen::Vector3d(0.3, 0.2, -0.05);
  const auto truth = [](int i) { return btrf::poseFromMatrix(frame(i).world_from_camera); };
  ros::Time stamp;
  const auto step = [&](int image, const btrf::Pose& odom_from_camera) {
    stamp = ros::Time::now();
    sendOdomToCamera(broadcaster, odom_from_camera, stamp);
    ros::WallDuration(0.05).sleep();
    publish(makeInput(image, stamp));
    const std::optional<RelocalizationResult> r = waitResult(stamp);
    EXPECT_TRUE(r) << "no result for frame " << image;
    return r.value_or(RelocalizationResult{});
  };
  const auto expectMapToOdom = [&](const btrf::Pose& expected, const std::string& when) {
    // The node sends map -> odom before ~result, but on another connection: give it time to arrive. Until it has,
    // canTransform would succeed at once from the previous map -> odom that the node re-sends at tf_rate_hz.
    ros::WallDuration(0.3).sleep();
    std::string error;
    ASSERT_TRUE(tf.canTransform("map", "odom", stamp + ros::Duration(0.1), ros::Duration(2.0), &error)) << error;
    const btrf::Pose map_from_odom =
        btrf::ros::transformFromMsg(tf.lookupTransform("map", "odom", stamp + ros::Duration(0.1)).transform);
    const btrf::PoseError e = btrf::poseError(map_from_odom.matrix(), expected.matrix());
    EXPECT_LT(e.translation_m, 0.05) << when;
    EXPECT_LT(e.rotation_deg, 3.0) << when;
  };
  // The node kept the map -> odom of the previous test (another drift): to it this odometry is a jump, applied
  // after confirm_frames frames. From then on every consistent frame is applied.
  for (int i : {20, 22, 24}) step(i, drift * truth(i));
  for (int i : {26, 28}) {
    const RelocalizationResult r = step(i, drift * truth(i));
    expectAccurate(r, i);
  }
  expectMapToOdom(drift.inverse(), "after consistent frames");

  // A confident wrong pose: the image of frame 44 while odometry says the camera went on to frame 28's pose.
  RelocalizationResult r = step(44, drift * truth(28));
  EXPECT_FALSE(r.success) << "a pose 1 m away from odometry was applied";
  EXPECT_NE(r.failure_reason.find("odometry gate"), std::string::npos) << r.failure_reason;
  EXPECT_LT(errorToTruth(r.pose.pose, 44).translation_m, 0.05) << "the rejected pose is still on ~result";
  EXPECT_FALSE(poseAt(stamp)) << "a rejected pose was published on ~pose";
  expectMapToOdom(drift.inverse(), "after the injected frame");

  // Kidnapped to frames 0, 2, 4: odometry moves on from frame 28's pose with the true relative motion.
  const btrf::Pose odom_base = drift * truth(28) * truth(0).inverse();
  const btrf::Pose jumped = truth(0) * (drift * truth(28)).inverse();  // the new map -> odom
  for (int k : {0, 2}) {
    r = step(k, odom_base * truth(k));
    EXPECT_FALSE(r.success) << "kidnapped frame " << k << " applied before confirm_frames";
    EXPECT_NE(r.failure_reason.find("odometry gate"), std::string::npos) << r.failure_reason;
  }
  expectMapToOdom(drift.inverse(), "after two kidnapped frames");
  r = step(4, odom_base * truth(4));
  expectAccurate(r, 4);
  expectMapToOdom(jumped, "after the third kidnapped frame");
}

TEST_F(Odom, PoseFusedWithOdometryByALinearFilterStaysWithinThreeSigma) {
  // What an EKF (robot_localization's pose0 beside odom0) does with ~pose, reduced to a linear Kalman filter of
  // the camera position in map: predict with the odometry's motion, update with ~pose's position and its
  // covariance (docs/ros.md, "Fusing the pose"). Its state must stay within 3 sigma of the truth.
  tf2_ros::TransformBroadcaster broadcaster;
  ros::WallDuration(1.0).sleep();
  btrf::Pose drift = btrf::Pose::Identity();  // translation only: odometry's motion is the same in map
  drift.translation() = Eigen::Vector3d(-0.2, 0.35, 0.02);
  std::optional<Eigen::Vector3d> x;
  Eigen::Matrix3d p = Eigen::Matrix3d::Zero();
  Eigen::Vector3d last_odom = Eigen::Vector3d::Zero();
  int updates = 0, checked = 0;
  std::vector<int> frames;
  for (int i = 20; i < 30; ++i) frames.push_back(i);  // two training blocks of the fixture scene, in order
  for (int i = 40; i < 50; ++i) frames.push_back(i);
  for (int i : frames) {
    const btrf::Pose truth = btrf::poseFromMatrix(frame(i).world_from_camera);
    const btrf::Pose odom_from_camera = drift * truth;
    const ros::Time stamp = ros::Time::now();
    sendOdomToCamera(broadcaster, odom_from_camera, stamp);
    ros::WallDuration(0.05).sleep();
    publish(makeInput(i, stamp));
    ASSERT_TRUE(waitResult(stamp)) << "no result for frame " << i;
    if (x) {  // predict: the odometry's motion, with 2 mm of noise per step
      *x += odom_from_camera.translation() - last_odom;
      p += Eigen::Matrix3d::Identity() * 0.002 * 0.002;
    }
    last_odom = odom_from_camera.translation();
    if (const std::optional<PoseWithCovarianceStamped> pose = poseAt(stamp)) {
      const Eigen::Vector3d z(pose->pose.pose.position.x, pose->pose.pose.position.y, pose->pose.pose.position.z);
      Eigen::Matrix3d r;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) r(a, b) = pose->pose.covariance[a * 6 + b];
      if (!x) {
        x = z;
        p = r;
      } else {
        const Eigen::Matrix3d k = p * (p + r).inverse();
        *x += k * (z - *x);
        p = (Eigen::Matrix3d::Identity() - k) * p;
      }
      ++updates;
    }
    if (!x) continue;
    ++checked;
    const Eigen::Vector3d e = *x - truth.translation();
    for (int a = 0; a < 3; ++a)
      EXPECT_LE(std::abs(e[a]), 3.0 * std::sqrt(p(a, a)))
          << "frame " << i << " axis " << a << ": error " << e[a] << " m, sigma " << std::sqrt(p(a, a));
  }
  EXPECT_GE(updates, 15) << "too few poses reached the filter";
  EXPECT_GE(checked, 18);
}

TEST_F(Odom, OdometryGapOrLateGivesAWarningAndNoTransform) {
  // tf2 interpolates odom -> camera between the samples around a stamp however far apart they are. A frame
  // whose stamp falls in a hole of the odometry, or whose odometry comes after the frame was processed, must
  // give its pose but no map -> odom; on-time odometry gives one again.
  std::mutex mutex;
  std::map<ros::Time, btrf::Pose> map_odom;  // by stamp, as published on /tf
  std::vector<std::string> warnings;
  ros::Subscriber tf_sub = nh_.subscribe<tf2_msgs::TFMessage>("/tf", 100, [&](const tf2_msgs::TFMessage::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex);
    for (const geometry_msgs::TransformStamped& t : m->transforms)
      if (t.header.frame_id == "map" && t.child_frame_id == "odom")
        map_odom[t.header.stamp] = btrf::ros::transformFromMsg(t.transform);
  });
  ros::Subscriber log_sub =
      nh_.subscribe<rosgraph_msgs::Log>("/rosout", 100, [&](const rosgraph_msgs::Log::ConstPtr& m) {
        std::lock_guard<std::mutex> lock(mutex);
        if (m->level >= rosgraph_msgs::Log::WARN) warnings.push_back(m->msg);
      });
  const auto published = [&](const ros::Time& stamp) -> std::optional<btrf::Pose> {
    std::lock_guard<std::mutex> lock(mutex);
    const auto found = map_odom.find(stamp + ros::Duration(0.1));  // stamped image stamp + transform_tolerance
    if (found == map_odom.end()) return std::nullopt;
    return found->second;
  };
  tf2_ros::TransformBroadcaster broadcaster;
  ros::WallDuration(1.0).sleep();
  btrf::Pose drift = btrf::Pose::Identity();
  drift.translation() = Eigen::Vector3d(0.4, -0.3, 0.05);
  const auto sendOdom = [&](int i, const ros::Time& stamp) {
    sendOdomToCamera(broadcaster, drift * btrf::poseFromMatrix(frame(i).world_from_camera), stamp);
  };

  // A hole: odometry 0.8 s apart (frames 10 and 18, far apart) around the image stamp of frame 14.
  const ros::Time before = ros::Time::now();
  sendOdom(10, before);
  ros::WallDuration(0.8).sleep();
  const ros::Time in_hole = before + ros::Duration(0.4);
  sendOdom(18, ros::Time::now());
  ros::WallDuration(0.1).sleep();
  publish(makeInput(14, in_hole));
  std::optional<RelocalizationResult> r = waitResult(in_hole);
  ASSERT_TRUE(r);
  expectAccurate(*r, 14);  // the pose itself is published
  ros::WallDuration(0.5).sleep();
  EXPECT_FALSE(published(in_hole)) << "map -> odom built from odometry interpolated across a 0.8 s hole";
  {
    std::lock_guard<std::mutex> lock(mutex);
    EXPECT_TRUE(std::any_of(warnings.begin(), warnings.end(), [](const std::string& w) {
      return w.find("max_odom_gap") != std::string::npos;
    })) << "no warning naming max_odom_gap";
  }

  // Late: the odometry of the frame's stamp comes 0.5 s after its result.
  const ros::Time late = ros::Time::now();
  publish(makeInput(16, late));
  r = waitResult(late);
  ASSERT_TRUE(r);
  expectAccurate(*r, 16);
  ros::WallDuration(0.5).sleep();
  sendOdom(16, late);
  ros::WallDuration(0.5).sleep();
  EXPECT_FALSE(published(late)) << "map -> odom without odometry at the image stamp";

  // On time again: map -> odom for the frame, equal to drift^-1. The node may still hold the previous test's
  // map -> odom (another drift): the odometry gate applies this drift after confirm_frames (3) frames.
  ros::Time on_time;
  for (int k = 0; k < 3; ++k) {
    on_time = ros::Time::now();
    sendOdom(12, on_time);
    ros::WallDuration(0.05).sleep();
    publish(makeInput(12, on_time));
    r = waitResult(on_time);
    ASSERT_TRUE(r);
  }
  expectAccurate(*r, 12);
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(2.0);
  while (!published(on_time) && ros::WallTime::now() < deadline) ros::WallDuration(0.02).sleep();
  const std::optional<btrf::Pose> map_from_odom = published(on_time);
  ASSERT_TRUE(map_from_odom) << "no map -> odom once odometry is on time";
  const btrf::PoseError e = btrf::poseError(map_from_odom->matrix(), drift.inverse().matrix());
  EXPECT_LT(e.translation_m, 0.05);
  EXPECT_LT(e.rotation_deg, 5.0);
}

TEST_F(BaseFrame, PoseOfTheBaseFrameAndOneParentPerFrame) {
  // A driver-like tree camera_link -> optical frame, no odometry, base_frame camera_link: the relocalizer
  // reports and publishes map -> camera_link, never map -> optical frame (it has a parent already); the model's
  // frame is placed in the map by ~map_from_model.
  std::vector<double> m;
  ASSERT_TRUE(ros::param::get("/relocalizer/map_from_model", m));
  btrf::ros::NodeOptions placed;
  placed.map_from_model = m;
  ASSERT_NO_THROW(placed.validate());
  const btrf::Pose map_from_model = placed.mapFromModel();
  ASSERT_FALSE(map_from_model.matrix().isIdentity(1e-3)) << "base_frame.test sets no map_from_model";
  tf2_ros::Buffer tf;
  tf2_ros::TransformListener listener(tf);
  tf2_ros::TransformBroadcaster broadcaster;
  ros::WallDuration(1.0).sleep();
  btrf::Pose link_from_camera = btrf::Pose::Identity();  // REP-103 body frame -> optical frame
  link_from_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  link_from_camera.translation() = Eigen::Vector3d(0.02, -0.045, 0.0);
  for (int i : {11, 13, 15}) {
    const ros::Time stamp = ros::Time::now();
    geometry_msgs::TransformStamped t;
    t.header.stamp = stamp;
    t.header.frame_id = "camera_link";
    t.child_frame_id = kCameraFrame;
    t.transform = btrf::ros::transformToMsg(link_from_camera);
    broadcaster.sendTransform(t);
    ros::WallDuration(0.05).sleep();
    publish(makeInput(i, stamp));
    const std::optional<RelocalizationResult> r = waitResult(stamp);
    ASSERT_TRUE(r);
    ASSERT_TRUE(r->success) << r->failure_reason;
    EXPECT_EQ(r->child_frame_id, "camera_link");
    const btrf::Pose truth =
        map_from_model * btrf::poseFromMatrix(frame(i).world_from_camera) * link_from_camera.inverse();
    const btrf::PoseError e = btrf::poseError(btrf::ros::poseFromMsg(r->pose.pose).matrix(), truth.matrix());
    EXPECT_LT(e.translation_m, 0.05) << "frame " << i;
    EXPECT_LT(e.rotation_deg, 5.0) << "frame " << i;
    std::string error;
    ASSERT_TRUE(tf.canTransform("map", "camera_link", stamp, ros::Duration(2.0), &error)) << error;
    const btrf::Pose from_tf = btrf::ros::transformFromMsg(tf.lookupTransform("map", "camera_link", stamp).transform);
    EXPECT_LT(btrf::poseError(from_tf.matrix(), btrf::ros::poseFromMsg(r->pose.pose).matrix()).translation_m, 1e-6);
    std::string parent;
    ASSERT_TRUE(tf._getParent(kCameraFrame, ros::Time(), parent));
    EXPECT_EQ(parent, "camera_link") << "the optical frame got a second parent";
  }
  // ~map_cloud (latched): the map beside the model (btrf_train wrote it), placed by map_from_model.
  std::string model;
  ASSERT_TRUE(ros::param::get("/relocalizer/model", model));
  const btrf::MapCloud file = btrf::loadMapCloud(btrf::mapPathFor(model));
  sensor_msgs::PointCloud2::ConstPtr map =
      ros::topic::waitForMessage<sensor_msgs::PointCloud2>("/relocalizer/map_cloud", ros::Duration(5.0));
  ASSERT_TRUE(map) << "no ~map_cloud";
  EXPECT_EQ(map->header.frame_id, "map");
  ASSERT_EQ(size_t(map->width) * map->height, file.size());
  ASSERT_GE(map->point_step, 12u);
  float xyz[3];
  std::memcpy(xyz, map->data.data(), sizeof xyz);  // x, y, z first
  const Eigen::Vector3d expected = map_from_model * Eigen::Vector3d(file[0].x, file[0].y, file[0].z);
  EXPECT_NEAR(xyz[0], expected.x(), 1e-4);
  EXPECT_NEAR(xyz[1], expected.y(), 1e-4);
  EXPECT_NEAR(xyz[2], expected.z(), 1e-4);
}

TEST_F(MaxRate, FramesBeyondTheRateAreSkippedNotCountedAsDropped) {
  // max_rate_hz 2 in the .test file: 30 frames at 20 Hz (1.5 s of stamps) give at most 4 processed frames.
  std::vector<Input> inputs;
  for (int k = 0; k < 30; ++k) inputs.push_back(makeInput(kTestFrames[k % 10], ros::Time(0)));
  std::vector<ros::Time> stamps;
  for (Input& in : inputs) {
    stamps.push_back(ros::Time::now());
    in.color->header.stamp = in.info->header.stamp = in.depth->header.stamp = stamps.back();
    publish(in);
    ros::WallDuration(0.05).sleep();
  }
  ros::WallDuration(2.0).sleep();
  std::vector<RelocalizationResult> processed;
  for (const ros::Time& s : stamps)
    if (const auto r = waitResult(s, 0.0)) processed.push_back(*r);
  ASSERT_GE(processed.size(), 1u);
  EXPECT_LE(processed.size(), 4u);
  for (size_t k = 1; k < processed.size(); ++k)
    EXPECT_GE((processed[k].header.stamp - processed[k - 1].header.stamp).toSec(), 0.95 * 0.5);
}

TEST_F(Reconfigure, RuntimeChangesTakeEffectOnTheNextFrame) {
  // A C++ dynamic_reconfigure client, as rqt_reconfigure or `rosrun dynamic_reconfigure dynparam` would be.
  dynamic_reconfigure::Client<btrf_relocalization::RelocalizerConfig> client("/relocalizer");
  btrf_relocalization::RelocalizerConfig config;
  ASSERT_TRUE(client.getCurrentConfiguration(config, ros::Duration(10.0))) << "no dynamic_reconfigure server";
  EXPECT_EQ(config.max_leaves, btrf::PredictionOptions{}.max_leaves) << "the server must start from the values in use";
  EXPECT_EQ(config.min_inliers, btrf::RgbdRelocalizerOptions{}.min_inliers);

  auto relocalizeFrame = [this](int i) {
    const ros::Time stamp = publishFrame(i);
    const auto r = waitResult(stamp);
    EXPECT_TRUE(r) << "no result for frame " << i;
    return r ? *r : RelocalizationResult{};
  };
  const RelocalizationResult before = relocalizeFrame(10);
  expectAccurate(before, 10);
  const int64_t per_pixel_descent = static_cast<int64_t>(before.correspondences) * btrf_test::kFixtureTrees;
  EXPECT_GT(before.leaves_examined, per_pixel_descent) << "N_max 16 must backtrack beyond the first leaf";

  // min_inliers above any possible inlier count, and no keypoint stage (it has its own bar, keypoint_min_inliers):
  // the next frame fails, naming the threshold.
  config.min_inliers = 100000;
  config.keypoint_stage = 0;
  ASSERT_TRUE(client.setConfiguration(config));
  EXPECT_EQ(config.min_inliers, 100000) << "the server answers with the configuration in use";
  EXPECT_EQ(config.keypoint_stage, 0);
  const RelocalizationResult strict = relocalizeFrame(11);
  EXPECT_FALSE(strict.success);
  EXPECT_NE(strict.failure_reason.find("min_inliers 100000"), std::string::npos) << strict.failure_reason;
  EXPECT_EQ(strict.keypoint_matches, -1) << "keypoint_stage 0: the stage did not run";

  // Back to 30, and N_max 1: plain descent, exactly one leaf per pixel and tree.
  config.min_inliers = 30;
  config.keypoint_stage = 1;
  config.max_leaves = 1;
  ASSERT_TRUE(client.setConfiguration(config));
  const RelocalizationResult descent = relocalizeFrame(12);
  expectAccurate(descent, 12);
  EXPECT_EQ(descent.leaves_examined, static_cast<int64_t>(descent.correspondences) * btrf_test::kFixtureTrees);

  // max_margin above any feature margin: the paper's fixed N_max, more leaves than with the default margin.
  config.max_leaves = 16;
  config.max_margin = 1000.0;
  ASSERT_TRUE(client.setConfiguration(config));
  const RelocalizationResult fixed = relocalizeFrame(14);
  expectAccurate(fixed, 14);
  EXPECT_GT(fixed.leaves_examined, before.leaves_examined) << "max_margin 1000 must examine more than max_margin 4";

  // A value outside the cfg's range is clamped by the server, never applied as is.
  config.max_leaves = 100000;
  ASSERT_TRUE(client.setConfiguration(config));
  EXPECT_LE(config.max_leaves, 256);
  const RelocalizationResult clamped = relocalizeFrame(13);
  expectAccurate(clamped, 13);
  EXPECT_LE(clamped.leaves_examined, static_cast<int64_t>(clamped.correspondences) * btrf_test::kFixtureTrees * 256);
}

TEST_F(OnDemand, SubscribesOnlyWhileARelocalizationIsPendingAndGivesExactlyOneResult) {
  // lazy_subscribe (the default): no subscription to the cameras, no result, until asked.
  ros::WallDuration(1.0).sleep();
  EXPECT_TRUE(cameraSubscribers(false)) << "on_demand subscribed to the cameras before any request";
  for (int i = 10; i < 13; ++i) {
    publishFrame(i);
    ros::WallDuration(0.1).sleep();
  }
  EXPECT_EQ(resultCount(), 0u) << "on_demand published a result without a trigger";
  EXPECT_EQ(poseCount(), 0u);

  // A camera driver streams frame 15 at 10 Hz: ~relocalize subscribes and relocalizes the next frame.
  Streamer driver([this](const ros::Time& stamp) { publish(makeInput(15, stamp)); }, 10.0);
  const ros::Time asked = ros::Time::now();
  const ros::WallTime called = ros::WallTime::now();
  const auto res = relocalize(5.0);
  std::printf("on_demand, lazy_subscribe: ~relocalize answered in %.0f ms (subscribing, the first frame of a 10 Hz "
              "stream, relocalizing): %s\n", 1e3 * (ros::WallTime::now() - called).toSec(), res.message.c_str());
  ASSERT_TRUE(res.success) << res.message;
  EXPECT_GE(res.pose.header.stamp, asked) << "a frame published before the request cannot have been received";
  const btrf::PoseError e = errorToTruth(res.pose.pose.pose, 15);
  EXPECT_LT(e.translation_m, 0.05);
  EXPECT_LT(e.rotation_deg, 5.0);
  ros::WallDuration(1.0).sleep();
  ASSERT_EQ(resultCount(), 1u);
  EXPECT_EQ(poseCount(), 1u);
  EXPECT_TRUE(waitResult(res.pose.header.stamp, 0.0));
  // The request is answered: unsubscribed after the 2 s linger, although the driver still streams.
  EXPECT_TRUE(waitCameraSubscribers(false, 6.0)) << "still subscribed to the cameras after the request";

  // tracking_lost true: subscribed again until exactly one more result, on a frame that arrives after it.
  std_msgs::Bool lost;
  lost.data = true;
  lost_pub_.publish(lost);
  EXPECT_TRUE(waitCameraSubscribers(true, 3.0)) << "tracking_lost did not subscribe to the cameras";
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(10.0);
  while (resultCount() < 2 && ros::WallTime::now() < deadline) ros::WallDuration(0.05).sleep();
  ros::WallDuration(1.0).sleep();
  EXPECT_EQ(resultCount(), 2u) << "tracking_lost true must give exactly one result";
  EXPECT_TRUE(waitCameraSubscribers(false, 6.0)) << "still subscribed to the cameras after the trigger's frame";

  // tracking_lost false: no trigger, no subscription.
  lost.data = false;
  lost_pub_.publish(lost);
  ros::WallDuration(1.0).sleep();
  EXPECT_TRUE(cameraSubscribers(false)) << "tracking_lost false subscribed to the cameras";
  EXPECT_EQ(resultCount(), 2u) << "tracking_lost false must not trigger";
}

// A second relocalizer in on_demand.test: continuous mode with publish_tf false on /camera2: subscribed to the
// cameras only while something subscribes to one of its outputs.
TEST_F(OnDemand, ContinuousWithoutTfSubscribesOnlyWhileItsOutputsAreSubscribed) {
  ros::Publisher color = nh_.advertise<sensor_msgs::Image>("/camera2/rgb/image_raw", 1);
  ros::Publisher info = nh_.advertise<sensor_msgs::CameraInfo>("/camera2/rgb/camera_info", 1);
  ros::Publisher depth = nh_.advertise<sensor_msgs::Image>("/camera2/depth_registered/image_raw", 1);
  const auto subscribers = [&](bool on) {
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
    const auto ok = [&] {
      const uint32_t n[3] = {color.getNumSubscribers(), info.getNumSubscribers(), depth.getNumSubscribers()};
      return on ? n[0] > 0 && n[1] > 0 && n[2] > 0 : n[0] == 0 && n[1] == 0 && n[2] == 0;
    };
    while (!ok() && ros::WallTime::now() < deadline) ros::WallDuration(0.02).sleep();
    return ok();
  };
  ASSERT_TRUE(ros::service::waitForService("/relocalizer_idle/relocalize", ros::Duration(30.0)));
  ros::WallDuration(1.5).sleep();
  EXPECT_TRUE(subscribers(false)) << "subscribed to the cameras with publish_tf false and no output subscriber";
  {
    const boost::function<void(const PoseWithCovarianceStamped::ConstPtr&)> ignore = [](const auto&) {};
    ros::Subscriber pose = nh_.subscribe<PoseWithCovarianceStamped>("/relocalizer_idle/pose", 1, ignore);
    EXPECT_TRUE(subscribers(true)) << "a subscriber of ~pose did not make it subscribe to the cameras";
  }
  EXPECT_TRUE(subscribers(false)) << "still subscribed to the cameras after ~pose lost its subscriber";
  {
    const boost::function<void(const RelocalizationResult::ConstPtr&)> ignore = [](const auto&) {};
    ros::Subscriber result = nh_.subscribe<RelocalizationResult>("/relocalizer_idle/result", 1, ignore);
    EXPECT_TRUE(subscribers(true)) << "a subscriber of ~result did not make it subscribe to the cameras";
  }
  EXPECT_TRUE(subscribers(false));
}

TEST_F(BadInput, BadFramesFailWithAReasonAndTheNodeCarriesOn) {
  struct Case {
    const char* what;
    std::function<void(Input*)> corrupt;
    const char* reason;
  };
  const std::vector<Case> cases = {
      {"colour encoding", [](Input* in) { in->color->encoding = "bgr16"; }, "encoding 'bgr16'"},
      {"depth encoding", [](Input* in) { in->depth->encoding = "8UC1"; }, "expected 16UC1"},
      {"size mismatch",
       [](Input* in) {
         in->depth->width /= 2;
         in->depth->height /= 2;
         in->depth->step /= 2;
         in->depth->data.resize(in->depth->step * in->depth->height);
       },
       "but depth is 160x120"},
      {"all-invalid depth", [](Input* in) { std::fill(in->depth->data.begin(), in->depth->data.end(), 0); },
       "valid depth"},
      {"NaN camera_info", [](Input* in) { in->info->K[0] = std::nan(""); }, "camera_info"},
      {"zero camera_info", [](Input* in) { in->info->K[4] = 0.0; }, "camera_info"},
      {"short data", [](Input* in) { in->color->data.resize(100); }, "bytes of data"},
      {"empty frame_id", [](Input* in) { in->color->header.frame_id.clear(); }, "frame_id"},
  };
  for (const Case& c : cases) {
    Input in = makeInput(12, ros::Time::now(), true);
    c.corrupt(&in);
    publish(in);
    const std::optional<RelocalizationResult> r = waitResult(in.color->header.stamp);
    ASSERT_TRUE(r) << c.what << ": no ~result";
    EXPECT_FALSE(r->success) << c.what;
    EXPECT_NE(r->failure_reason.find(c.reason), std::string::npos) << c.what << ": " << r->failure_reason;
    EXPECT_FALSE(poseAt(in.color->header.stamp)) << c.what << ": a failure must not reach ~pose";
  }
  const std::optional<RelocalizationResult> good = waitResult(publishFrame(12));
  ASSERT_TRUE(good) << "the node died on bad input";
  expectAccurate(*good, 12);
}

TEST_F(BadInput, DepthWithAnotherFrameIdGivesOneWarningAndAPose) {
  // Unregistered depth (a driver's depth/image_raw instead of depth_registered) has the depth camera's frame_id.
  std::mutex mutex;
  std::vector<std::string> warnings;
  ros::Subscriber log_sub =
      nh_.subscribe<rosgraph_msgs::Log>("/rosout", 100, [&](const rosgraph_msgs::Log::ConstPtr& m) {
        std::lock_guard<std::mutex> lock(mutex);
        if (m->level >= rosgraph_msgs::Log::WARN && m->msg.find("registered") != std::string::npos)
          warnings.push_back(m->msg);
      });
  ros::WallDuration(0.5).sleep();
  for (int k = 0; k < 2; ++k) {
    Input in = makeInput(12, ros::Time::now(), true);
    in.depth->header.frame_id = "camera_depth_optical_frame";
    publish(in);
    const std::optional<RelocalizationResult> r = waitResult(in.color->header.stamp);
    ASSERT_TRUE(r) << "no ~result";
    expectAccurate(*r, 12);  // a warning only: the pose is still computed
  }
  ros::WallDuration(1.0).sleep();
  std::lock_guard<std::mutex> lock(mutex);
  ASSERT_EQ(warnings.size(), 1u) << "one warning for the pair of frame ids, not one per frame";
  EXPECT_NE(warnings[0].find("camera_depth_optical_frame"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find(kCameraFrame), std::string::npos) << warnings[0];
}

TEST_F(BadInput, MissingInputsAreNamedByTheService) {
  {
    Streamer no_info([this](const ros::Time& s) { publish(makeInput(12, s), true, false, true); }, 10.0);
    ros::WallDuration(2.5).sleep();
    const auto res = relocalize(1.0);
    EXPECT_FALSE(res.success);
    EXPECT_NE(res.message.find("no camera_info"), std::string::npos) << res.message;
  }
  {
    Streamer no_depth([this](const ros::Time& s) { publish(makeInput(12, s), true, true, false); }, 10.0);
    ros::WallDuration(2.5).sleep();
    const auto t0 = std::chrono::steady_clock::now();
    const auto res = relocalize(1.0);
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.8);
    EXPECT_FALSE(res.success);
    EXPECT_NE(res.message.find("needs depth"), std::string::npos) << res.message;
  }
  const std::optional<RelocalizationResult> good = waitResult(publishFrame(13));
  ASSERT_TRUE(good);
  expectAccurate(*good, 13);
}

TEST_F(BadInput, CorruptModelIsRejectedAndTheOldOneKept) {
  const std::string model = ros::param::param<std::string>("~model", "");
  ASSERT_FALSE(model.empty()) << "the .test file must set ~model";
  const std::string corrupt = "/tmp/btrf_rostest_corrupt_" + std::to_string(::getpid()) + ".btrf";
  {
    std::ifstream in(model, std::ios::binary);
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GT(bytes.size(), 1000u);
    bytes[bytes.size() / 2] ^= 0x5a;  // the checksum no longer matches
    std::ofstream(corrupt, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  const auto res = loadModel(corrupt);
  std::remove(corrupt.c_str());
  EXPECT_FALSE(res.success);
  EXPECT_NE(res.message.find("cannot load model"), std::string::npos) << res.message;
  EXPECT_NE(res.message.find("still using"), std::string::npos) << res.message;
  const auto missing = loadModel("/nonexistent/model.btrf");
  EXPECT_FALSE(missing.success);
  const std::optional<RelocalizationResult> good = waitResult(publishFrame(14));
  ASSERT_TRUE(good);
  expectAccurate(*good, 14);
}

// Two copies of one model, 5 m apart (the copy's placement file beside it), loaded as one set by ~load_model
// ("a.btrf,b.btrf"): without a prior the node says it cannot tell them apart rather than guess; with a prior near
// the copy the pose is there (~result names the model), near the original it is there; then the model alone again.
TEST_F(BadInput, TwoCopiesOfAModelAreRefusedWithoutAPriorAndToldApartByOne) {
  const std::string model = ros::param::param<std::string>("~model", "");
  ASSERT_FALSE(model.empty()) << "the .test file must set ~model";
  const std::string dir = "/tmp/btrf_rostest_copies_" + std::to_string(::getpid());
  ASSERT_EQ(std::system(("mkdir -p " + dir).c_str()), 0);
  const std::string copy = dir + "/copy.btrf";
  const auto copyFile = [](const std::string& from, const std::string& to) {
    std::ifstream in(from, std::ios::binary);
    std::ofstream(to, std::ios::binary) << in.rdbuf();
  };
  copyFile(model, copy);
  copyFile(btrf::mapPathFor(model), btrf::mapPathFor(copy));  // the verifier's map
  {
    std::ofstream placement(dir + "/copy.placement.yaml");
    placement << "map_from_model: [5, 0, 0, 0, 0, 0, 1]\n";
  }
  const auto loaded = loadModel(model + "," + copy);
  ASSERT_TRUE(loaded.success) << loaded.message;
  EXPECT_NE(loaded.message.find("2 models"), std::string::npos) << loaded.message;
  ros::Publisher prior_pub = nh_.advertise<PoseWithCovarianceStamped>("/initialpose", 1);
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(10.0);
  while (prior_pub.getNumSubscribers() == 0 && ros::WallTime::now() < deadline) ros::WallDuration(0.05).sleep();
  const auto sendPrior = [&](const btrf::Pose& pose) {
    PoseWithCovarianceStamped m;
    m.header.frame_id = "map";
    m.header.stamp = ros::Time::now();
    m.pose.pose = btrf::ros::poseToMsg(pose);
    for (int i = 0; i < 3; ++i) {
      m.pose.covariance[i * 7] = 0.2 * 0.2;                            // 20 cm
      m.pose.covariance[(i + 3) * 7] = std::pow(10.0 * M_PI / 180.0, 2);  // 10 deg
    }
    prior_pub.publish(m);
    ros::WallDuration(0.3).sleep();
  };
  const std::string original = model.substr(model.find_last_of('/') + 1, model.size() - model.find_last_of('/') - 6);
  const btrf::Pose truth = btrf::poseFromMatrix(frame(20).world_from_camera);
  std::optional<RelocalizationResult> r = waitResult(publishFrame(20));
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->success) << "two copies: a guess";
  EXPECT_NE(r->failure_reason.find("cannot tell the models apart"), std::string::npos) << r->failure_reason;
  btrf::Pose there = truth;
  there.translation() += Eigen::Vector3d(5.0, 0.0, 0.0);
  sendPrior(there);
  r = waitResult(publishFrame(20));
  ASSERT_TRUE(r);
  ASSERT_TRUE(r->success) << r->failure_reason;
  EXPECT_EQ(r->model, "copy");
  EXPECT_NEAR(r->pose.pose.position.x, there.translation().x(), 0.1);
  sendPrior(truth);
  r = waitResult(publishFrame(20));
  ASSERT_TRUE(r);
  ASSERT_TRUE(r->success) << r->failure_reason;
  EXPECT_EQ(r->model, original);
  expectAccurate(*r, 20);
  {  // /diagnostics: each model's accepted poses (one each so far)
    std::mutex mutex;
    std::string per_model;
    const ros::Subscriber sub = nh_.subscribe<diagnostic_msgs::DiagnosticArray>(
        "/diagnostics", 10, [&](const diagnostic_msgs::DiagnosticArray::ConstPtr& msg) {
          for (const diagnostic_msgs::DiagnosticStatus& st : msg->status)
            for (const diagnostic_msgs::KeyValue& kv : st.values)
              if (kv.key == "poses per model") {
                std::lock_guard<std::mutex> lock(mutex);
                per_model = kv.value;
              }
        });
    const ros::WallTime until = ros::WallTime::now() + ros::WallDuration(5.0);
    while (ros::WallTime::now() < until) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (!per_model.empty()) break;
      }
      ros::WallDuration(0.05).sleep();
    }
    std::lock_guard<std::mutex> lock(mutex);
    EXPECT_NE(per_model.find("copy 1 (50 %)"), std::string::npos) << per_model;
    EXPECT_NE(per_model.find(original + " 1 (50 %)"), std::string::npos) << per_model;
  }
  ASSERT_TRUE(loadModel(model).success);
  r = waitResult(publishFrame(20));
  ASSERT_TRUE(r);
  expectAccurate(*r, 20);
  EXPECT_EQ(r->model, "") << "one model: no name";
  std::system(("rm -rf " + dir).c_str());
}

TEST_F(NoModel, ServiceSaysWhyThenLoadModelWorks) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto res = relocalize(0.0);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 0.5);
  EXPECT_FALSE(res.success);
  EXPECT_NE(res.message.find("no model loaded"), std::string::npos) << res.message;
  EXPECT_NE(res.message.find("/nonexistent/missing.btrf"), std::string::npos) << res.message;
  publishFrame(12);
  ros::WallDuration(0.5).sleep();
  EXPECT_EQ(resultCount(), 0u);

  const std::string model = ros::param::param<std::string>("~model", "");
  const auto loaded = loadModel(model);
  ASSERT_TRUE(loaded.success) << loaded.message;
  const std::optional<RelocalizationResult> r = waitResult(publishFrame(12));
  ASSERT_TRUE(r);
  expectAccurate(*r, 12);
  const auto again = relocalize(1.0);
  EXPECT_TRUE(again.success) << again.message;
}

// Live learning (learn.test: ~learn true, ~learn_structure the fixture model, no ~model). The test plays a SLAM
// stack: the training frames with their true pose on tf (map -> camera) are learnt from (no ~result), then the
// unseen test frames without tf are relocalized with what was learnt; tracking_lost true makes a frame with tf
// a relocalized one; /diagnostics reports the learning; ~save_model writes a model that openRelocalizer opens
// (atomically, over an existing file); ~reset_model empties the leaves (the next frame fails with a reason).
TEST_F(Learn, LearnsFromTfThenRelocalizesWithoutItSavesAndResets) {
  ASSERT_TRUE(ros::service::waitForService("/relocalizer/save_model", ros::Duration(10.0)));
  ASSERT_TRUE(ros::service::waitForService("/relocalizer/reset_model", ros::Duration(10.0)));
  std::mutex diag_mutex;
  std::map<std::string, std::string> diag;  // the relocalizer's last status, by key
  ros::Subscriber diag_sub = nh_.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 10, [&](const diagnostic_msgs::DiagnosticArrayConstPtr& a) {
        for (const auto& st : a->status) {
          if (st.name.find("relocalizer") == std::string::npos) continue;
          std::lock_guard<std::mutex> lock(diag_mutex);
          for (const auto& kv : st.values) diag[kv.key] = kv.value;
        }
      });
  tf2_ros::TransformBroadcaster broadcaster;
  ros::WallDuration(1.0).sleep();  // /tf is not latched: the node's listener connects first
  const auto publishWithTf = [&](int i) {
    const ros::Time stamp = ros::Time::now();
    geometry_msgs::TransformStamped t;
    t.header.stamp = stamp;
    t.header.frame_id = "map";
    t.child_frame_id = kCameraFrame;
    t.transform = btrf::ros::transformToMsg(btrf::poseFromMatrix(frame(i).world_from_camera));
    broadcaster.sendTransform(t);
    ros::WallDuration(0.02).sleep();
    publish(makeInput(i, stamp));
    return stamp;
  };
  // Learning: the 30 training frames at about 15 Hz (2 s) with their pose on tf; the first is the first keyframe.
  std::vector<int> training;
  for (int i = 0; i < scene().frameCount(); ++i)
    if (scene().isTraining(i)) training.push_back(i);
  ASSERT_EQ(training.size(), 30u);
  const size_t results_before = resultCount();
  const auto first_keyframe = std::chrono::steady_clock::now();
  std::vector<ros::Time> learning_stamps;
  for (int i : training) {
    learning_stamps.push_back(publishWithTf(i));
    ros::WallDuration(0.047).sleep();
  }
  const double learning_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - first_keyframe).count();
  // Without tf: the unseen test frames are relocalized with what was learnt. The first frame without tf ends the
  // learning (flush): the map thread then builds the map of every keyframe, which the verifier scores against;
  // under a loaded ctest it came after the next frames, whose poses the verifier refused on a partial map (63 % of
  // a frame explained). So the frames are judged once the map has every keyframe.
  std::optional<double> first_success_s;
  {
    const ros::Time stamp = publishFrame(kTestFrames[0]);
    const std::optional<RelocalizationResult> r = waitResult(stamp);
    ASSERT_TRUE(r) << "no ~result for test frame " << kTestFrames[0];
    if (r->success)
      first_success_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - first_keyframe).count();
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(30.0);
    bool mapped = false;
    while (!mapped && ros::WallTime::now() < deadline) {
      ros::WallDuration(0.1).sleep();
      std::lock_guard<std::mutex> lock(diag_mutex);
      mapped = !diag["map keyframes"].empty() && diag["map keyframes"] == diag["keyframes added"];
    }
    std::lock_guard<std::mutex> lock(diag_mutex);
    ASSERT_TRUE(mapped) << "the learnt map never had every keyframe: " << diag["map keyframes"] << " of "
                        << diag["keyframes added"];
  }
  int successes = 0;
  for (int i : kTestFrames) {
    const ros::Time stamp = publishFrame(i);
    const std::optional<RelocalizationResult> r = waitResult(stamp);
    ASSERT_TRUE(r) << "no ~result for test frame " << i;
    if (r->success && !first_success_s)
      first_success_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - first_keyframe).count();
    successes += r->success;
    if (r->success) {
      const btrf::PoseError e = errorToTruth(r->pose.pose, i);
      std::printf("learn: test frame %d: %.1f cm, %.2f deg, %d inliers\n", i, 100 * e.translation_m, e.rotation_deg,
                  r->inliers);
    } else {
      std::printf("learn: test frame %d: %s\n", i, r->failure_reason.c_str());
    }
    expectAccurate(*r, i);
  }
  ASSERT_TRUE(first_success_s);
  std::printf(
      "learn: first successful relocalization %.2f s after the first keyframe (learning took %.2f s of "
      "it); %d of %zu test frames relocalized\n",
      *first_success_s, learning_s, successes, std::size(kTestFrames));
  EXPECT_LT(*first_success_s, 5.0);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (size_t k = results_before; k < results_.size(); ++k)
      for (const ros::Time& s : learning_stamps)
        EXPECT_NE(results_[k].header.stamp, s) << "a learning frame was relocalized (a ~result for it)";
  }
  // tracking_lost true: a frame with its pose on tf is relocalized, not learnt from; false: learnt from again.
  std_msgs::Bool lost;
  lost.data = true;
  lost_pub_.publish(lost);
  ros::WallDuration(0.2).sleep();
  {
    const ros::Time stamp = publishWithTf(12);
    const std::optional<RelocalizationResult> r = waitResult(stamp, 10.0);
    ASSERT_TRUE(r) << "tracking_lost true: the frame with tf was not relocalized";
    expectAccurate(*r, 12);
  }
  lost.data = false;
  lost_pub_.publish(lost);
  ros::WallDuration(0.2).sleep();
  {
    const ros::Time stamp = publishWithTf(5);
    EXPECT_FALSE(waitResult(stamp, 1.5)) << "tracking_lost false: a frame with tf must be learnt from";
  }
  // A pose interpolated across a gap wider than learn_max_tf_gap (0.25 s: samples 0.3 s before and after the
  // image) is no SLAM pose: the frame is relocalized.
  {
    const ros::Time stamp = ros::Time::now();
    for (const double dt : {-0.3, 0.3}) {
      geometry_msgs::TransformStamped t;
      t.header.stamp = stamp + ros::Duration(dt);
      t.header.frame_id = "map";
      t.child_frame_id = kCameraFrame;
      t.transform = btrf::ros::transformToMsg(btrf::poseFromMatrix(frame(14).world_from_camera));
      broadcaster.sendTransform(t);
    }
    ros::WallDuration(0.05).sleep();
    publish(makeInput(14, stamp));
    const std::optional<RelocalizationResult> r = waitResult(stamp, 10.0);
    ASSERT_TRUE(r) << "a frame whose tf pose spans a 0.6 s gap was learnt from instead of relocalized";
    expectAccurate(*r, 14);
    // /diagnostics says why it did not learn.
    std::string why;
    const ros::WallTime until = ros::WallTime::now() + ros::WallDuration(3.0);
    while (why.find("gap") == std::string::npos && ros::WallTime::now() < until) {
      ros::WallDuration(0.1).sleep();
      std::lock_guard<std::mutex> lock(diag_mutex);
      why = diag["learning"];
    }
    EXPECT_NE(why.find("gap"), std::string::npos) << why;
  }
  // /diagnostics (1 Hz) reports the learning.
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
  int keyframes = 0, filled = 0;
  while (ros::WallTime::now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(diag_mutex);
      if (diag.count("keyframes added") && diag.count("leaves filled") && diag.count("last swap age s")) {
        keyframes = std::stoi(diag["keyframes added"]);
        filled = std::stoi(diag["leaves filled"]);
        if (keyframes > 0) break;
      }
    }
    ros::WallDuration(0.1).sleep();
  }
  {
    std::lock_guard<std::mutex> lock(diag_mutex);
    std::printf(
        "learn: diagnostics: %d keyframes added, %d of %s leaves filled, reservoirs %s MB, last swap %s s ago\n",
        keyframes, filled, diag["leaves total"].c_str(), diag["reservoir MB"].c_str(), diag["last swap age s"].c_str());
  }
  EXPECT_GT(keyframes, 1);
  EXPECT_LE(keyframes, 31);
  EXPECT_GT(filled, 0);
  // ~save_model over an existing file: a model that openRelocalizer opens and that relocalizes a test frame.
  const std::string path =
      ros::param::param<std::string>("~save_dir", "/tmp") + "/learnt_" + std::to_string(::getpid()) + ".btrf";
  { std::ofstream(path) << "an older file"; }
  btrf_relocalization::SaveModel save;
  save.request.path = path;
  ASSERT_TRUE(ros::service::call("/relocalizer/save_model", save));
  ASSERT_TRUE(save.response.success) << save.response.message;
  std::shared_ptr<const btrf::Relocalizer> saved;
  ASSERT_NO_THROW(saved = btrf::openRelocalizer(path, btrf::PipelineOptions()));
  const btrf::RelocalizationResult core = saved->relocalize(frame(14));
  ASSERT_TRUE(core.success) << core.failure_reason;
  EXPECT_LT(btrf::poseError(core.world_from_camera.matrix(), frame(14).world_from_camera).translation_m, 0.05);
  std::remove(path.c_str());
  save.request.path = "/nonexistent_dir/learnt.btrf";
  ASSERT_TRUE(ros::service::call("/relocalizer/save_model", save));
  EXPECT_FALSE(save.response.success);
  EXPECT_FALSE(save.response.message.empty());
  // ~reset_model: the leaves are empty, the next frame fails with a reason.
  std_srvs::Trigger reset;
  ASSERT_TRUE(ros::service::call("/relocalizer/reset_model", reset));
  ASSERT_TRUE(reset.response.success) << reset.response.message;
  const ros::Time stamp = publishFrame(16);
  const std::optional<RelocalizationResult> r = waitResult(stamp);
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->success);
  EXPECT_NE(r->failure_reason.find("leaf with samples"), std::string::npos) << r->failure_reason;
}

// learn_on_demand.test: ~learn true in on_demand mode. Frames with tf are learnt from, frames without are not
// relocalized until asked: tracking_lost true gives exactly one result (the last frame, with what was learnt),
// and ~relocalize answers with a pose.
TEST_F(LearnOnDemand, LearnsFromTfAndRelocalizesOnlyWhenAsked) {
  tf2_ros::TransformBroadcaster broadcaster;
  ros::WallDuration(1.0).sleep();
  const size_t before = resultCount();
  for (int i = 0; i < scene().frameCount(); ++i) {
    if (!scene().isTraining(i)) continue;
    const ros::Time stamp = ros::Time::now();
    geometry_msgs::TransformStamped t;
    t.header.stamp = stamp;
    t.header.frame_id = "map";
    t.child_frame_id = kCameraFrame;
    t.transform = btrf::ros::transformToMsg(btrf::poseFromMatrix(frame(i).world_from_camera));
    broadcaster.sendTransform(t);
    ros::WallDuration(0.02).sleep();
    publish(makeInput(i, stamp));
    ros::WallDuration(0.047).sleep();
  }
  for (int i : {10, 11}) {
    const ros::Time stamp = publishFrame(i);
    EXPECT_FALSE(waitResult(stamp, 0.7)) << "on_demand: frame " << i << " relocalized unasked";
  }
  EXPECT_EQ(resultCount(), before) << "a result while learning or unasked";
  const ros::Time stamp = publishFrame(12);
  ros::WallDuration(0.1).sleep();
  std_msgs::Bool lost;
  lost.data = true;
  lost_pub_.publish(lost);
  const std::optional<RelocalizationResult> r = waitResult(stamp, 10.0);
  ASSERT_TRUE(r) << "tracking_lost true: no result for the last frame";
  expectAccurate(*r, 12);
  publishFrame(13);
  ros::WallDuration(1.0).sleep();
  EXPECT_EQ(resultCount(), before + 1) << "tracking_lost gives exactly one result";
  const ros::Time s14 = publishFrame(14);
  const auto res = relocalize(2.0);
  ASSERT_TRUE(res.success) << res.message;
  EXPECT_EQ(res.pose.header.stamp, s14);
  EXPECT_LT(errorToTruth(res.pose.pose.pose, 14).translation_m, 0.05);
}

TEST(Parameters, ConfigFileEqualsTheCompiledDefaults) {
  // The .test file loads config/relocalizer.yaml into /yaml_check.
  ASSERT_TRUE(ros::param::has("/yaml_check/num_pixels")) << "config/relocalizer.yaml was not loaded";
  btrf::ros::NodeOptions node;
  btrf::PipelineOptions pipeline;
  std::vector<std::string> unknown;
  btrf::ros::readParameters(ros::NodeHandle("/yaml_check"), &node, &pipeline, &unknown);
  EXPECT_TRUE(unknown.empty()) << unknown.front();
  const btrf::ros::NodeOptions n0;
  EXPECT_EQ(node.model, n0.model);
  EXPECT_EQ(node.mode, n0.mode);
  EXPECT_EQ(node.max_rate_hz, n0.max_rate_hz);
  EXPECT_EQ(node.lazy_subscribe, n0.lazy_subscribe);
  EXPECT_EQ(node.exact_sync, n0.exact_sync);
  EXPECT_EQ(node.use_depth, n0.use_depth);
  EXPECT_EQ(node.queue_size, n0.queue_size);
  EXPECT_EQ(node.max_sync_interval, n0.max_sync_interval);
  EXPECT_EQ(node.map_frame, n0.map_frame);
  EXPECT_EQ(node.odom_frame, n0.odom_frame);
  EXPECT_EQ(node.base_frame, n0.base_frame);
  EXPECT_EQ(node.map_from_model, n0.map_from_model);
  EXPECT_EQ(node.publish_tf, n0.publish_tf);
  EXPECT_EQ(node.transform_tolerance, n0.transform_tolerance);
  EXPECT_EQ(node.tf_rate_hz, n0.tf_rate_hz);
  EXPECT_EQ(node.tf_lookup_timeout, n0.tf_lookup_timeout);
  EXPECT_EQ(node.max_odom_gap, n0.max_odom_gap);
  EXPECT_EQ(node.gate_mahalanobis, n0.gate_mahalanobis);
  EXPECT_EQ(node.confirm_frames, n0.confirm_frames);
  EXPECT_EQ(node.max_frame_age, n0.max_frame_age);
  EXPECT_EQ(node.relocalize_timeout, n0.relocalize_timeout);
  EXPECT_EQ(node.diagnostics_window, n0.diagnostics_window);
  EXPECT_EQ(node.learn, n0.learn);
  EXPECT_EQ(node.learn_structure, n0.learn_structure);
  EXPECT_EQ(node.learn_max_tf_gap, n0.learn_max_tf_gap);
  EXPECT_EQ(node.learn_frame_backlog, n0.learn_frame_backlog);
  // Every row of the learner's table is in the file, with the struct's default.
  for (const btrf::LearningOptionSpec& spec : btrf::learningOptionsTable()) {
    EXPECT_TRUE(ros::param::has(std::string("/yaml_check/") + spec.name)) << spec.name << " missing from the yaml";
    EXPECT_EQ(spec.format(node.learning), spec.format(n0.learning)) << spec.name;
  }
  EXPECT_TRUE(btrf::sameLearningOptions(node.learning, n0.learning));
  // Every row of the options table is in the file, with the struct's default.
  const btrf::PipelineOptions defaults;
  for (const btrf::OptionSpec& spec : btrf::optionsTable()) {
    EXPECT_TRUE(ros::param::has(std::string("/yaml_check/") + spec.name)) << spec.name << " missing from the yaml";
    EXPECT_EQ(btrf::formatValue(spec, pipeline), btrf::formatValue(spec, defaults)) << spec.name;
  }
  EXPECT_TRUE(btrf::sameOptions(pipeline, defaults, false));
}

TEST(Parameters, BadValuesNameTheParameter) {
  std::vector<std::pair<std::string, XmlRpc::XmlRpcValue>> cases = {
      {"num_pixels", XmlRpc::XmlRpcValue(-1)},
      {"min_inliers", XmlRpc::XmlRpcValue("many")},
      {"mode", XmlRpc::XmlRpcValue("sometimes")},
      {"inlier_threshold_m", XmlRpc::XmlRpcValue(0.0)},
      {"min_inlier_ratio", XmlRpc::XmlRpcValue(1.5)},
      {"queue_size", XmlRpc::XmlRpcValue(0)},
      {"map_frame", XmlRpc::XmlRpcValue("")},
      {"exact_sync", XmlRpc::XmlRpcValue(1)},
      {"map_from_model", XmlRpc::XmlRpcValue("0 0 0 0 0 0 1")},
      {"learn", XmlRpc::XmlRpcValue("yes")},
      {"learn_max_tf_gap", XmlRpc::XmlRpcValue(-0.1)},
      {"learn_frame_backlog", XmlRpc::XmlRpcValue(0)},
      {"learn_reservoir_size", XmlRpc::XmlRpcValue(0)},
  };
  XmlRpc::XmlRpcValue six, zero_quaternion;
  for (int i = 0; i < 6; ++i) six[i] = 0.0;
  for (int i = 0; i < 7; ++i) zero_quaternion[i] = 0.0;
  cases.push_back({"map_from_model", six});
  cases.push_back({"map_from_model", zero_quaternion});
  for (const auto& c : cases) {
    const std::string ns = "/bad_parameters/" + c.first;
    ros::param::set(ns + "/" + c.first, c.second);
    btrf::ros::NodeOptions node;
    btrf::PipelineOptions pipeline;
    try {
      btrf::ros::readParameters(ros::NodeHandle(ns), &node, &pipeline);
      ADD_FAILURE() << c.first << ": accepted";
    } catch (const std::exception& e) {
      EXPECT_EQ(std::string(e.what()).rfind("~" + c.first + ":", 0), 0u) << e.what();
    }
  }
}

TEST(Parameters, TheNodeRefusesToStartWithABadValue) {
  const std::string node = ros::param::param<std::string>("~node", "");
  ASSERT_FALSE(node.empty());
  const std::string cmd = "timeout 30 " + node + " __name:=bad_relocalizer _num_hypotheses:=0 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[512];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = ::pclose(pipe);
  EXPECT_NE(status, 0) << output;
  EXPECT_NE(output.find("~num_hypotheses"), std::string::npos) << output;
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_relocalizer_ros");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  ros::NodeHandle nh;  // keeps the node up while the tests run
  const int result = RUN_ALL_TESTS();
  ros::shutdown();
  return result;
}
