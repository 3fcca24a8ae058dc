// The ROS wrapper's pieces that need no master: message conversions, the covariance for ROS, the latest-frame
// hand-over, the statistics and the tf sample record.
#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "btrf/error.h"
#include "btrf/ros/conversions.h"
#include "btrf/ros/latest_frame_slot.h"
#include "btrf/ros/sampled_tf_listener.h"
#include "btrf/ros/statistics.h"

using namespace btrf;
using namespace btrf::ros;

namespace {

sensor_msgs::Image image(int w, int h, const std::string& encoding, int bytes_per_pixel, int padding = 0) {
  sensor_msgs::Image m;
  m.width = w;
  m.height = h;
  m.encoding = encoding;
  m.step = w * bytes_per_pixel + padding;
  m.data.assign(static_cast<size_t>(m.step) * h, 0);
  return m;
}

sensor_msgs::CameraInfo info(int w, int h) {
  sensor_msgs::CameraInfo c;
  c.width = w;
  c.height = h;
  c.K = {500.0, 0, w / 2.0, 0, 500.0, h / 2.0, 0, 0, 1};
  return c;
}

template <typename F>
std::string errorOf(F f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Conversions, ColourEncodingsAndPaddedRows) {
  sensor_msgs::Image bgr = image(4, 3, "bgr8", 3, 5);
  bgr.data[bgr.step * 2 + 3 * 1 + 0] = 10;  // (row 2, col 1) B
  bgr.data[bgr.step * 2 + 3 * 1 + 2] = 30;  // R
  cv::Mat m = colorToBgr(bgr);
  EXPECT_EQ(m.type(), CV_8UC3);
  EXPECT_EQ(m.data, bgr.data.data()) << "bgr8 is wrapped without a copy";
  EXPECT_EQ(m.at<cv::Vec3b>(2, 1), cv::Vec3b(10, 0, 30));

  sensor_msgs::Image rgb = image(4, 3, "rgb8", 3, 1);
  rgb.data[rgb.step * 1 + 3 * 2 + 0] = 30;  // R
  rgb.data[rgb.step * 1 + 3 * 2 + 2] = 10;  // B
  EXPECT_EQ(colorToBgr(rgb).at<cv::Vec3b>(1, 2), cv::Vec3b(10, 0, 30));

  sensor_msgs::Image mono = image(4, 3, "mono8", 1, 3);
  mono.data[mono.step * 2 + 3] = 77;
  EXPECT_EQ(colorToBgr(mono).at<cv::Vec3b>(2, 3), cv::Vec3b(77, 77, 77));

  EXPECT_NE(errorOf([] { colorToBgr(image(4, 3, "bgr16", 6)); }).find("encoding 'bgr16'"), std::string::npos);
  EXPECT_NE(errorOf([] { colorToBgr(image(4, 3, "32FC1", 4)); }).find("encoding '32FC1'"), std::string::npos);
  EXPECT_NE(errorOf([] { colorToBgr(image(4, 3, "bgra8", 3)); }).find("smaller than width * 4"), std::string::npos);
  sensor_msgs::Image short_step = image(4, 3, "bgr8", 3);
  short_step.step = 8;
  EXPECT_NE(errorOf([&] { colorToBgr(short_step); }).find("step 8"), std::string::npos);
  sensor_msgs::Image short_data = image(4, 3, "bgr8", 3);
  short_data.data.resize(20);
  EXPECT_NE(errorOf([&] { colorToBgr(short_data); }).find("bytes of data"), std::string::npos);
}

// The encodings of common drivers (ZED and Azure Kinect bgra8, rgba8, USB cameras yuv422, raw Bayer) through
// cv_bridge: the same BGR image as bgr8, exactly where the encoding is lossless.
TEST(Conversions, DriverColourEncodingsGiveTheBgr8Image) {
  cv::Mat bgr(6, 8, CV_8UC3);
  cv::randu(bgr, 0, 255);
  btrf::RgbdFrame frame;
  frame.color = bgr;
  frame.camera.width = 8;
  frame.camera.height = 6;
  frame.camera.fx = frame.camera.fy = 5;
  std_msgs::Header header;
  for (const char* e : {"bgr8", "rgb8", "bgra8", "rgba8"}) {
    FrameMessageOptions o;
    o.color_encoding = e;
    o.row_padding = 4;
    const FrameMessages m = frameToMessages(frame, header, o);
    EXPECT_EQ(m.color.encoding, e);
    EXPECT_EQ(cv::norm(colorToBgr(m.color), bgr, cv::NORM_INF), 0.0) << e;
  }
  // yuv422 (UYVY) shares U and V between pixel pairs: a smooth image comes back within a few grey levels.
  cv::Mat smooth(6, 8, CV_8UC3);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 8; ++c) smooth.at<cv::Vec3b>(r, c) = cv::Vec3b(40 + 10 * c, 90 + 5 * r, 200 - 8 * c);
  frame.color = smooth;
  FrameMessageOptions yuv;
  yuv.color_encoding = "yuv422";
  const FrameMessages m = frameToMessages(frame, header, yuv);
  EXPECT_EQ(m.color.step, 16u);
  EXPECT_LE(cv::norm(colorToBgr(m.color), smooth, cv::NORM_INF), 12.0);
  // Bayer RGGB: each pixel holds one channel; demosaicking gives a BGR image of the same size.
  sensor_msgs::Image bayer = image(8, 6, "bayer_rggb8", 1);
  for (size_t i = 0; i < bayer.data.size(); ++i) bayer.data[i] = static_cast<uint8_t>(100);
  const cv::Mat demosaicked = colorToBgr(bayer);
  EXPECT_EQ(demosaicked.type(), CV_8UC3);
  EXPECT_EQ(demosaicked.at<cv::Vec3b>(3, 3), cv::Vec3b(100, 100, 100));
}

TEST(Conversions, DepthConventionsOfRep118) {
  sensor_msgs::Image mm = image(3, 2, "16UC1", 2, 2);
  const uint16_t v = 1234, big = 0x0102;
  std::memcpy(&mm.data[mm.step + 2], &v, 2);  // (1, 1)
  cv::Mat d = depthToMetres(mm);
  EXPECT_FLOAT_EQ(d.at<float>(1, 1), 1.234f);
  EXPECT_TRUE(std::isnan(d.at<float>(0, 0))) << "0 mm is invalid";
  mm.is_bigendian = 1;
  std::memcpy(&mm.data[mm.step + 2], &big, 2);  // bytes 02 01 read big-endian: 0x0201 = 513 mm
  EXPECT_FLOAT_EQ(depthToMetres(mm).at<float>(1, 1), 0.513f);

  sensor_msgs::Image m = image(3, 2, "32FC1", 4, 4);
  const float a = 2.5f, inf = std::numeric_limits<float>::infinity();
  std::memcpy(&m.data[m.step + 8], &a, 4);  // (1, 2)
  std::memcpy(&m.data[0], &inf, 4);
  d = depthToMetres(m);
  EXPECT_FLOAT_EQ(d.at<float>(1, 2), 2.5f);
  EXPECT_TRUE(std::isnan(d.at<float>(0, 0))) << "non-finite is invalid";
  EXPECT_NE(errorOf([] { depthToMetres(image(3, 2, "8UC1", 1)); }).find("16UC1"), std::string::npos);
}

TEST(Conversions, CameraInfoBinningRoiAndRectifiedTopics) {
  // A 640x480 calibration; P differs from K as after rectification.
  sensor_msgs::CameraInfo full = info(640, 480);
  full.K = {500.0, 0, 320.0, 0, 510.0, 240.0, 0, 0, 1};
  full.P = {480.0, 0, 318.0, 0, 0, 490.0, 236.0, 0, 0, 0, 1, 0};
  full.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  CameraModel c = cameraModelFromInfo(full, 640, 480);
  EXPECT_EQ(c.fx, 500.0);
  EXPECT_EQ(c.cy, 240.0);
  c = cameraModelFromInfo(full, 640, 480, true);  // rectified images: P
  EXPECT_EQ(c.fx, 480.0);
  EXPECT_EQ(c.fy, 490.0);
  EXPECT_EQ(c.cx, 318.0);
  EXPECT_EQ(c.cy, 236.0);
  sensor_msgs::CameraInfo no_p = full;
  no_p.P = {};  // a driver that leaves P zero: K
  EXPECT_EQ(cameraModelFromInfo(no_p, 640, 480, true).fx, 500.0);

  // Binning 2x2: a 320x240 image with half the focal lengths and principal point (image_geometry).
  sensor_msgs::CameraInfo binned = full;
  binned.binning_x = binned.binning_y = 2;
  c = cameraModelFromInfo(binned, 320, 240);
  EXPECT_DOUBLE_EQ(c.fx, 250.0);
  EXPECT_DOUBLE_EQ(c.fy, 255.0);
  EXPECT_DOUBLE_EQ(c.cx, 160.0);
  EXPECT_DOUBLE_EQ(c.cy, 120.0);
  EXPECT_EQ(c.width, 320);
  EXPECT_NE(errorOf([&] { cameraModelFromInfo(binned, 640, 480); }).find("after binning and ROI"), std::string::npos);

  // ROI: a 200x100 crop at (100, 50) keeps the focal lengths and shifts the principal point.
  sensor_msgs::CameraInfo cropped = full;
  cropped.roi.x_offset = 100;
  cropped.roi.y_offset = 50;
  cropped.roi.width = 200;
  cropped.roi.height = 100;
  c = cameraModelFromInfo(cropped, 200, 100);
  EXPECT_DOUBLE_EQ(c.fx, 500.0);
  EXPECT_DOUBLE_EQ(c.cx, 220.0);
  EXPECT_DOUBLE_EQ(c.cy, 190.0);
  EXPECT_EQ(c.height, 100);

  EXPECT_TRUE(isRectifiedTopic("/camera/rgb/image_rect_color"));
  EXPECT_TRUE(isRectifiedTopic("image_rect"));
  EXPECT_FALSE(isRectifiedTopic("/camera/rgb/image_raw"));
  EXPECT_FALSE(isRectifiedTopic("/camera/image_rect_color/raw"));  // a transport's sub-topic is not the image
  EXPECT_FALSE(isRectifiedTopic("/camera/color/image_raw"));
}

TEST(Conversions, FrameChecksSizesAndIntrinsics) {
  const sensor_msgs::Image color = image(8, 6, "bgr8", 3);
  const sensor_msgs::Image depth = image(8, 6, "32FC1", 4);
  const RgbdFrame f = frameFromMessages(color, info(8, 6), &depth);
  EXPECT_EQ(f.camera.fx, 500.0);
  EXPECT_EQ(f.camera.cx, 4.0);
  EXPECT_EQ(f.depth.type(), CV_32FC1);
  EXPECT_TRUE(frameFromMessages(color, info(8, 6), nullptr).depth.empty());
  EXPECT_EQ(frameFromMessages(color, info(0, 0), &depth).camera.width, 8) << "0x0 camera_info takes the image size";

  const sensor_msgs::Image small = image(4, 3, "16UC1", 2);
  EXPECT_NE(errorOf([&] { frameFromMessages(color, info(8, 6), &small); }).find("but depth is 4x3"), std::string::npos);
  EXPECT_NE(errorOf([&] { frameFromMessages(color, info(16, 12), &depth); }).find("camera_info is 16x12"),
            std::string::npos);
  sensor_msgs::CameraInfo nan = info(8, 6);
  nan.K[0] = std::nan("");
  EXPECT_NE(errorOf([&] { frameFromMessages(color, nan, &depth); }).find("invalid intrinsics"), std::string::npos);
  sensor_msgs::CameraInfo zero = info(8, 6);
  zero.K[4] = 0.0;
  EXPECT_NE(errorOf([&] { frameFromMessages(color, zero, &depth); }).find("invalid intrinsics"), std::string::npos);
  sensor_msgs::CameraInfo distorted = info(8, 6);
  EXPECT_FALSE(hasDistortion(distorted));
  distorted.D = {0.1, 0, 0, 0, 0};
  EXPECT_TRUE(hasDistortion(distorted));
}

TEST(Conversions, HugeSizesAndMisalignedStepsAreErrorsNotOpenCvExceptions) {
  // Found by fuzz_ros_frame: sizes beyond int (or whose byte count wraps) and a 16-bit depth row step of an odd
  // number of bytes reached cv::Mat's constructor, which throws cv::Exception instead of btrf::Error.
  const sensor_msgs::Image color = image(8, 6, "bgr8", 3);
  sensor_msgs::Image odd = image(8, 6, "16UC1", 2, 1);  // step 17
  EXPECT_NE(errorOf([&] { frameFromMessages(color, info(8, 6), &odd); }).find("not a multiple of 2"),
            std::string::npos);
  sensor_msgs::Image huge = image(8, 6, "mono8", 1);
  huge.width = 0xffffffffu;
  huge.height = 0xffffffffu;
  huge.step = 0xffffffffu;  // step * (height - 1) + width wraps around in 64 bits: the data check alone passes
  EXPECT_NE(errorOf([&] { frameFromMessages(huge, info(0, 0), nullptr); }).find("more than 65535"), std::string::npos);
  sensor_msgs::Image wide = image(8, 6, "bgr8", 3);
  wide.width = 70000;
  EXPECT_NE(errorOf([&] { frameFromMessages(wide, info(0, 0), nullptr); }).find("more than 65535"), std::string::npos);
}

TEST(Conversions, PoseAndTransformRoundTrip) {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  p.translation() = Eigen::Vector3d(1.5, -0.25, 2.0);
  EXPECT_TRUE(poseFromMsg(poseToMsg(p)).isApprox(p, 1e-12));
  EXPECT_TRUE(transformFromMsg(transformToMsg(p)).isApprox(p, 1e-12));
  const geometry_msgs::Pose m = poseToMsg(p);
  EXPECT_DOUBLE_EQ(m.position.x, 1.5);
}

TEST(Conversions, CovarianceIsThatOfThePosePosition) {
  // A pure rotation uncertainty about the world origin moves a pose at c by dtheta x c.
  Covariance6d world = Covariance6d::Zero();
  world(5, 5) = 1e-4;  // yaw only
  const Eigen::Vector3d c(2.0, 0.0, 1.0);
  const Covariance6d ros = covarianceForPosition(world, c);
  // dc = dtheta_z * (z x c) = dtheta_z * (0, 2, 0): y variance 4e-4, x and z none, yaw unchanged.
  EXPECT_NEAR(ros(1, 1), 4e-4, 1e-15);
  EXPECT_NEAR(ros(0, 0), 0.0, 1e-15);
  EXPECT_NEAR(ros(2, 2), 0.0, 1e-15);
  EXPECT_NEAR(ros(5, 5), 1e-4, 1e-15);
  EXPECT_NEAR(ros(1, 5), 2e-4, 1e-15);
  EXPECT_TRUE(covarianceForPosition(world, Eigen::Vector3d::Zero()).isApprox(world));
  boost::array<double, 36> msg{};
  covarianceToMsg(ros, &msg);
  EXPECT_EQ(msg[1 * 6 + 5], ros(1, 5));
  EXPECT_EQ(msg[5 * 6 + 1], ros(5, 1));
}

TEST(Conversions, WorldSideCovarianceMovesIntoTheParentFrame) {
  // Numerical check: a small world-side perturbation (dt, dtheta) of model points, seen in the parent frame, is
  // the perturbation B (dt, dtheta) of parent points; the covariance follows as B cov B^T.
  Pose parent_from_model = Pose::Identity();
  parent_from_model.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -1).normalized()).toRotationMatrix();
  parent_from_model.translation() = Eigen::Vector3d(1.5, -0.4, 2.0);
  Eigen::Matrix<double, 6, 1> d;
  d << 1e-4, -2e-4, 3e-4, 2e-4, 1e-4, -3e-4;
  const Eigen::Vector3d x(0.3, -1.2, 2.5);  // a model point
  const Eigen::Vector3d moved = x + d.head<3>() + d.tail<3>().cross(x);
  const Eigen::Vector3d y = parent_from_model * x, y_moved = parent_from_model * moved;
  // The parent-side perturbation that moves y to y_moved, from B:
  Covariance6d one = d * d.transpose();
  const Covariance6d in_parent = worldSideInParent(one, parent_from_model);
  Eigen::SelfAdjointEigenSolver<Covariance6d> eig(in_parent);
  const Eigen::Matrix<double, 6, 1> dp = eig.eigenvectors().col(5) * std::sqrt(eig.eigenvalues()(5));
  const Eigen::Vector3d predicted_a = y + dp.head<3>() + dp.tail<3>().cross(y);
  const Eigen::Vector3d predicted_b = y - dp.head<3>() - dp.tail<3>().cross(y);  // the sign of an eigenvector
  EXPECT_LT(std::min((predicted_a - y_moved).norm(), (predicted_b - y_moved).norm()), 1e-9);
  // Identity: unchanged; a pure rotation about the origin rotates both blocks.
  EXPECT_TRUE(worldSideInParent(one, Pose::Identity()).isApprox(one));
  Covariance6d yaw = Covariance6d::Zero();
  yaw(5, 5) = 1e-4;
  Pose tilt = Pose::Identity();
  tilt.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();  // z -> -y
  const Covariance6d tilted = worldSideInParent(yaw, tilt);
  EXPECT_NEAR(tilted(4, 4), 1e-4, 1e-15);
  EXPECT_NEAR(tilted(5, 5), 0.0, 1e-15);
}

TEST(Conversions, PointsToCloud) {
  std_msgs::Header header;
  header.frame_id = "map";
  const sensor_msgs::PointCloud2 cloud = pointsToCloud({{1.f, 2.f, 3.f}, {-4.f, 5.f, 0.5f}}, header);
  EXPECT_EQ(cloud.header.frame_id, "map");
  EXPECT_EQ(cloud.width, 2u);
  EXPECT_EQ(cloud.height, 1u);
  ASSERT_EQ(cloud.fields.size(), 3u);
  EXPECT_EQ(cloud.fields[0].name, "x");
  float p[3];
  std::memcpy(p, &cloud.data[cloud.point_step], sizeof p);
  EXPECT_EQ(p[0], -4.f);
  EXPECT_EQ(p[1], 5.f);
  EXPECT_EQ(p[2], 0.5f);
}

TEST(LatestFrameSlot, KeepsOnlyTheNewestPendingFrameAndCountsDrops) {
  LatestFrameSlot<int> slot;
  slot.offer(1, true);
  slot.offer(2, true);   // replaces 1: dropped
  slot.offer(3, false);  // latest, not for processing
  LatestFrameSlot<int>::Entry e;
  ASSERT_TRUE(slot.takePending(&e));
  EXPECT_EQ(e.job, 2);
  EXPECT_EQ(slot.dropped(), 1u);
  EXPECT_EQ(slot.latest()->job, 3);
  slot.requestNext();
  slot.offer(4, false);  // processed because it was requested
  ASSERT_TRUE(slot.takePending(&e));
  EXPECT_EQ(e.job, 4);
  slot.offer(5, false);
  EXPECT_FALSE(slot.waitNewer(5, std::chrono::milliseconds(20)));
  std::thread later([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    slot.offer(6, false);
  });
  const auto next = slot.waitNewer(5, std::chrono::seconds(5));
  later.join();
  ASSERT_TRUE(next);
  EXPECT_EQ(next->job, 6);
  slot.stop();
  EXPECT_FALSE(slot.takePending(&e)) << "stop() releases the worker";
}

TEST(LatestFrameSlot, WithACapacityFramesWaitInArrivalOrderAndTheOldestIsDropped) {
  LatestFrameSlot<int> slot;
  slot.setCapacity(3);
  for (int i = 1; i <= 5; ++i) slot.offer(i, true);  // 1 and 2 dropped
  slot.offer(6, false);                               // latest, not for processing
  EXPECT_EQ(slot.dropped(), 2u);
  LatestFrameSlot<int>::Entry e;
  for (int want : {3, 4, 5}) {
    ASSERT_TRUE(slot.takePending(&e));
    EXPECT_EQ(e.job, want);
  }
  slot.submit(*slot.latest());  // the latest once, however often submitted
  slot.submit(*slot.latest());
  ASSERT_TRUE(slot.takePending(&e));
  EXPECT_EQ(e.job, 6);
  slot.offer(7, true);
  slot.offer(8, true);
  slot.setCapacity(1);  // back to the latest only: 7 is dropped
  EXPECT_EQ(slot.dropped(), 3u);
  ASSERT_TRUE(slot.takePending(&e));
  EXPECT_EQ(e.job, 8);
  slot.stop();
  EXPECT_FALSE(slot.takePending(&e));
}

TEST(ProcessingStatistics, SummarizesTheWindow) {
  ProcessingStatistics s(10.0);
  s.add(true, 100.0, 80.0);
  s.add(false, 300.0, 90.0);
  s.add(true, 200.0, 85.0);
  const ProcessingStatistics::Summary sum = s.summary();
  EXPECT_EQ(sum.frames, 3);
  EXPECT_NEAR(sum.success_ratio, 2.0 / 3.0, 1e-12);
  EXPECT_EQ(sum.latency_ms_median, 200.0);
  EXPECT_EQ(sum.latency_ms_max, 300.0);
  EXPECT_NEAR(sum.rate_hz, 0.3, 1e-12);
}

TEST(SampleTimes, GapIsTheSpacingOfTheSamplesAroundTheStamp) {
  SampleTimes s;
  const ::ros::Duration keep(10.0);
  EXPECT_TRUE(std::isinf(s.gapAt(::ros::Time(5.0))));
  for (double t : {1.0, 1.1, 1.2, 3.2, 3.3}) s.add(::ros::Time(t), keep);
  s.add(::ros::Time(2.0), keep);              // late: into its place
  s.add(::ros::Time(1.1), keep);              // repeated: once
  EXPECT_EQ(s.gapAt(::ros::Time(1.1)), 0.0);  // a sample at the stamp
  EXPECT_NEAR(s.gapAt(::ros::Time(1.15)), 0.1, 1e-9);
  EXPECT_NEAR(s.gapAt(::ros::Time(1.5)), 0.8, 1e-9);
  EXPECT_NEAR(s.gapAt(::ros::Time(2.5)), 1.2, 1e-9);
  EXPECT_TRUE(std::isinf(s.gapAt(::ros::Time(0.5)))) << "before the first sample";
  EXPECT_TRUE(std::isinf(s.gapAt(::ros::Time(3.4)))) << "after the last sample";
  s.add(::ros::Time(12.0), keep);  // the samples before 2.0 leave, as from tf2's cache
  EXPECT_TRUE(std::isinf(s.gapAt(::ros::Time(1.5))));
  EXPECT_NEAR(s.gapAt(::ros::Time(2.5)), 1.2, 1e-9);
}

TEST(SampleTimes, InterpolationGapOverTheMovingLinksOfTheChain) {
  // odom -> base (moving, samples at 1, 2, 4 s), base -> camera (static), map -> odom (moving, one sample),
  // odom -> wheel (moving, elsewhere in the tree).
  tf2::BufferCore buffer;
  SampleRecord samples;
  const auto set = [&](const std::string& parent, const std::string& child, double t, bool is_static) {
    geometry_msgs::TransformStamped m;
    m.header.frame_id = parent;
    m.header.stamp = ::ros::Time(t);
    m.child_frame_id = child;
    m.transform.rotation.w = 1.0;
    m.transform.translation.x = t;
    ASSERT_TRUE(buffer.setTransform(m, "test", is_static));
    if (!is_static) samples[child].add(m.header.stamp, buffer.getCacheLength());
  };
  for (double t : {1.0, 2.0, 4.0}) set("odom", "base", t, false);
  set("base", "camera", 0.0, true);
  for (double t : {0.5, 1.5, 2.5, 3.5, 4.5}) set("odom", "wheel", t, false);
  EXPECT_EQ(interpolationGap(buffer, samples, "odom", "camera", ::ros::Time(2.0)), 0.0);
  EXPECT_NEAR(interpolationGap(buffer, samples, "odom", "camera", ::ros::Time(1.5)), 1.0, 1e-9);
  EXPECT_NEAR(interpolationGap(buffer, samples, "odom", "camera", ::ros::Time(3.0)), 2.0, 1e-9);
  EXPECT_NEAR(interpolationGap(buffer, samples, "camera", "odom", ::ros::Time(3.0)), 2.0, 1e-9) << "either way";
  EXPECT_EQ(interpolationGap(buffer, samples, "base", "camera", ::ros::Time(3.0)), 0.0) << "static link only";
  // camera -> wheel crosses base (2 s apart at 3 s) and wheel (1 s apart): the widest counts.
  EXPECT_NEAR(interpolationGap(buffer, samples, "wheel", "camera", ::ros::Time(3.0)), 2.0, 1e-9);
  EXPECT_NEAR(interpolationGap(buffer, samples, "odom", "wheel", ::ros::Time(3.0)), 1.0, 1e-9);
  EXPECT_EQ(interpolationGap(buffer, samples, "odom", "camera", ::ros::Time()), 0.0) << "time 0: the latest";
}
