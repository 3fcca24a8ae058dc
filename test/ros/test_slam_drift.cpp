// Test node of test/ros/slam_drift.test: plays a SLAM stack beside the relocalizer (no SLAM package ships
// with Debian). For frame k of a sequence it publishes tf odom -> camera = drift(k) * truth(k), the truth
// being world_from_camera of btrf::SyntheticScene (the scene of the fixture model) and the drift growing with
// k, then the frame itself (colour, depth, camera_info) at 10 Hz; half-way it announces tracking loss on
// /slam/tracking_lost. The relocalizer (on_demand) must stay silent before, then correct map -> odom so that
// map -> camera is back on the truth, and no frame may ever have two parents in tf.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Bool.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/transform_broadcaster.h>
#include <boost/make_shared.hpp>

#include <btrf_relocalization/RelocalizationResult.h>

#include "btrf/synthetic/synthetic.h"
#include "fixture_scene.h"
#include "btrf/geometry/pose.h"
#include "btrf/ros/conversions.h"

namespace {

using btrf_relocalization::RelocalizationResult;

constexpr char kCameraFrame[] = "camera_rgb_optical_frame";
constexpr int kFrames = 30;        // scene frames 0..29: training block 0-9, test block 10-19, training 20-29
constexpr int kLossAt = kFrames / 2;  // tracking_lost true is published before frame 15 (test block)
constexpr double kRateHz = 10.0;
constexpr double kDriftPerFrameM = 0.01;    // 1 cm per frame ...
constexpr double kDriftPerFrameDeg = 0.3;   // ... and 0.3 deg per frame about z: 0.29 m / 8.7 deg at the end

// The scene of the fixture model (test/ros/fixture_scene.h).
const btrf::SyntheticScene& scene() { return btrf_test::fixtureScene(); }

// The SLAM stack's error at frame k: odom_from_map, growing with k.
btrf::Pose drift(int k) {
  btrf::Pose d = btrf::Pose::Identity();
  d.linear() = Eigen::AngleAxisd(k * kDriftPerFrameDeg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  d.translation() = k * kDriftPerFrameM * Eigen::Vector3d(0.8, -0.6, 0.0);
  return d;
}

struct Frame {
  btrf::Pose truth;  // map_from_camera
  sensor_msgs::ImagePtr color, depth;
  sensor_msgs::CameraInfoPtr info;
};

Frame makeFrame(int i) {
  const btrf::RgbdFrame f = scene().render(i);
  Frame out;
  out.truth = btrf::poseFromMatrix(f.world_from_camera);
  std_msgs::Header header;
  header.frame_id = kCameraFrame;
  btrf::ros::FrameMessageOptions o;
  o.depth_millimetres = false;
  btrf::ros::FrameMessages m = btrf::ros::frameToMessages(f, header, o);
  out.color = boost::make_shared<sensor_msgs::Image>(std::move(m.color));
  out.depth = boost::make_shared<sensor_msgs::Image>(std::move(m.depth));
  out.info = boost::make_shared<sensor_msgs::CameraInfo>(std::move(m.info));
  return out;
}

// Every transform seen on /tf and /tf_static: the parent of each child, and every second parent.
class TfWatch {
 public:
  explicit TfWatch(ros::NodeHandle& nh)
      : tf_sub_(nh.subscribe("/tf", 200, &TfWatch::onTf, this)),
        static_sub_(nh.subscribe("/tf_static", 20, &TfWatch::onTf, this)) {}

  std::vector<std::string> violations() {
    std::lock_guard<std::mutex> lock(mutex_);
    return violations_;
  }
  std::optional<std::string> parentOf(const std::string& child) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = parent_.find(child);
    if (it == parent_.end()) return std::nullopt;
    return it->second;
  }
  // map -> odom transforms seen (the relocalizer's corrections and their re-sends), in arrival order.
  std::vector<geometry_msgs::TransformStamped> mapToOdom() {
    std::lock_guard<std::mutex> lock(mutex_);
    return map_to_odom_;
  }

 private:
  void onTf(const tf2_msgs::TFMessage::ConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const geometry_msgs::TransformStamped& t : msg->transforms) {
      const auto [it, inserted] = parent_.emplace(t.child_frame_id, t.header.frame_id);
      if (!inserted && it->second != t.header.frame_id)
        violations_.push_back(t.child_frame_id + " has parents " + it->second + " and " + t.header.frame_id);
      if (t.header.frame_id == "map" && t.child_frame_id == "odom") map_to_odom_.push_back(t);
    }
  }

  std::mutex mutex_;
  std::map<std::string, std::string> parent_;
  std::vector<std::string> violations_;
  std::vector<geometry_msgs::TransformStamped> map_to_odom_;
  ros::Subscriber tf_sub_, static_sub_;
};

}  // namespace

TEST(SlamDrift, TrackingLossCorrectsMapToOdomWithOneParentPerFrame) {
  ros::NodeHandle nh;
  std::vector<Frame> frames;
  for (int k = 0; k < kFrames; ++k) frames.push_back(makeFrame(k));  // rendered before the clock starts

  std::mutex mutex;
  std::vector<RelocalizationResult> results;
  const ros::Subscriber result_sub =
      nh.subscribe<RelocalizationResult>("/relocalizer/result", 20, [&](const RelocalizationResult::ConstPtr& r) {
        std::lock_guard<std::mutex> lock(mutex);
        results.push_back(*r);
      });
  const auto resultCount = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    return results.size();
  };
  TfWatch watch(nh);
  tf2_ros::TransformBroadcaster broadcaster;
  ros::Publisher color_pub = nh.advertise<sensor_msgs::Image>("/camera/rgb/image_raw", 5);
  ros::Publisher info_pub = nh.advertise<sensor_msgs::CameraInfo>("/camera/rgb/camera_info", 5);
  ros::Publisher depth_pub = nh.advertise<sensor_msgs::Image>("/camera/depth_registered/image_raw", 5);
  ros::Publisher lost_pub = nh.advertise<std_msgs::Bool>("/slam/tracking_lost", 1);

  ASSERT_TRUE(ros::service::waitForService("/relocalizer/relocalize", ros::Duration(30.0)));
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(15.0);
  // The cameras are not waited for: on_demand with lazy_subscribe (config/relocalizer.yaml) subscribes to them
  // only when tracking is lost.
  while ((lost_pub.getNumSubscribers() == 0 || result_sub.getNumPublishers() == 0) && ros::WallTime::now() < deadline)
    ros::WallDuration(0.05).sleep();
  ASSERT_GT(lost_pub.getNumSubscribers(), 0u) << "the relocalizer does not subscribe to /slam/tracking_lost";
  ASSERT_GT(result_sub.getNumPublishers(), 0u) << "nobody publishes /relocalizer/result";
  ros::WallDuration(1.0).sleep();  // /tf is not latched: connect before the first transform

  std::map<ros::Time, int> frame_of_stamp;
  std::vector<ros::Time> stamps(kFrames);
  for (int k = 0; k < kFrames; ++k) {
    if (k == kLossAt) {
      // Before the loss the relocalizer (on_demand) computes and publishes nothing.
      EXPECT_EQ(resultCount(), 0u) << "on_demand relocalized before the tracking loss";
      EXPECT_TRUE(watch.mapToOdom().empty()) << "map -> odom published before the tracking loss";
      EXPECT_EQ(color_pub.getNumSubscribers() + depth_pub.getNumSubscribers() + info_pub.getNumSubscribers(), 0u)
          << "on_demand with lazy_subscribe subscribed to the cameras before the tracking loss";
      std_msgs::Bool lost;
      lost.data = true;
      lost_pub.publish(lost);
    }
    const ros::Time stamp = ros::Time::now();
    stamps[k] = stamp;
    frame_of_stamp[stamp] = k;
    geometry_msgs::TransformStamped odom_from_camera;
    odom_from_camera.header.stamp = stamp;
    odom_from_camera.header.frame_id = "odom";
    odom_from_camera.child_frame_id = kCameraFrame;
    odom_from_camera.transform = btrf::ros::transformToMsg(drift(k) * frames[k].truth);
    broadcaster.sendTransform(odom_from_camera);
    ros::WallDuration(0.02).sleep();  // the SLAM pose is in tf before the frame arrives
    Frame& f = frames[k];
    f.color->header.stamp = f.depth->header.stamp = f.info->header.stamp = stamp;
    color_pub.publish(f.color);
    info_pub.publish(f.info);
    depth_pub.publish(f.depth);
    ros::WallDuration(1.0 / kRateHz - 0.02).sleep();
  }

  // The one result the loss triggers, on the last frame before it or the next one.
  const ros::WallTime result_deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while (resultCount() == 0 && ros::WallTime::now() < result_deadline) ros::WallDuration(0.05).sleep();
  ASSERT_GE(resultCount(), 1u) << "no ~result after the tracking loss";
  ros::WallDuration(1.0).sleep();
  RelocalizationResult r;
  {
    std::lock_guard<std::mutex> lock(mutex);
    EXPECT_EQ(results.size(), 1u) << "one tracking loss, one relocalization";
    r = results.front();
  }
  ASSERT_TRUE(frame_of_stamp.count(r.header.stamp)) << "a result for a frame that was not published";
  const int k = frame_of_stamp[r.header.stamp];
  EXPECT_GE(k, kLossAt - 1) << "relocalized a frame older than the loss";
  ASSERT_TRUE(r.success) << "frame " << k << ": " << r.failure_reason;

  // The drift at that frame is real: map -> camera through the uncorrected odom is far from the truth.
  const btrf::Pose odom_from_camera = drift(k) * frames[k].truth;
  const btrf::PoseError before = btrf::poseError(odom_from_camera.matrix(), frames[k].truth.matrix());
  EXPECT_GT(before.translation_m, 0.1);

  // The correction: map -> odom stamped image stamp + transform_tolerance, composed with the SLAM stack's
  // odom -> camera at the image stamp, is the truth at that stamp.
  const std::vector<geometry_msgs::TransformStamped> corrections = watch.mapToOdom();
  ASSERT_FALSE(corrections.empty()) << "the relocalizer published no map -> odom";
  const geometry_msgs::TransformStamped& first = corrections.front();
  EXPECT_NEAR((first.header.stamp - r.header.stamp).toSec(), 0.1, 1e-3) << "not image stamp + transform_tolerance";
  const btrf::Pose map_from_odom = btrf::ros::transformFromMsg(first.transform);
  const btrf::PoseError after = btrf::poseError((map_from_odom * odom_from_camera).matrix(), frames[k].truth.matrix());
  std::printf(
      "slam_drift: tracking lost before frame %d, relocalized frame %d (%d inliers): map -> camera off the truth "
      "by %.3f m / %.2f deg through the drift, %.4f m / %.3f deg after the correction\n",
      kLossAt, k, r.inliers, before.translation_m, before.rotation_deg, after.translation_m, after.rotation_deg);
  EXPECT_LT(after.translation_m, 0.05) << "frame " << k;
  EXPECT_LT(after.rotation_deg, 5.0) << "frame " << k;
  const btrf::PoseError vs_drift = btrf::poseError(map_from_odom.matrix(), drift(k).inverse().matrix());
  EXPECT_LT(vs_drift.translation_m, 0.05);
  EXPECT_LT(vs_drift.rotation_deg, 5.0);

  // The correction is kept (re-sent, the same transform) and the tree is map -> odom -> camera throughout.
  ros::WallDuration(0.5).sleep();
  const std::vector<geometry_msgs::TransformStamped> later = watch.mapToOdom();
  EXPECT_GT(later.size(), corrections.size()) << "map -> odom is not re-sent";
  const btrf::PoseError resent =
      btrf::poseError(btrf::ros::transformFromMsg(later.back().transform).matrix(), map_from_odom.matrix());
  EXPECT_LT(resent.translation_m, 1e-6);
  EXPECT_EQ(watch.parentOf("odom").value_or("(none)"), "map");
  EXPECT_EQ(watch.parentOf(kCameraFrame).value_or("(none)"), "odom");
  EXPECT_FALSE(watch.parentOf("map")) << "map must stay the root";
  for (const std::string& v : watch.violations()) ADD_FAILURE() << v;
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_slam_drift");
  ros::AsyncSpinner spinner(2);
  spinner.start();
  ros::NodeHandle nh;  // keeps the node up while the test runs
  const int result = RUN_ALL_TESTS();
  ros::shutdown();
  return result;
}
