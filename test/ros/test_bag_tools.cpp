// btrf_dataset_to_bag and btrf_evaluate_bag (offline) without a master: a tiny synthetic flat folder into a
// bag, read back with rosbag::View; a hand-made recording of results evaluated against its ground truth.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <regex>
#include <sstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_msgs/TFMessage.h>

#include <btrf_relocalization/RelocalizationResult.h>

#include <Eigen/Geometry>

#include "btrf/geometry/pose.h"
#include "btrf/ros/conversions.h"

#include "btrf/synthetic/synthetic.h"
#include "ros/bag_reader.h"

namespace {

namespace fs = std::filesystem;

constexpr int kFrames = 12;

struct Command {
  int status = -1;
  std::string output;  // stdout and stderr
};

Command runTool(const std::string& tool, const std::string& args) {
  const fs::path log = fs::temp_directory_path() / ("btrf_bag_tools_" + std::to_string(::getpid()) + ".log");
  const std::string cmd = std::string(BTRF_TOOL_DIR) + "/" + tool + " " + args + " >" + log.string() + " 2>&1";
  Command c;
  const int raw = std::system(cmd.c_str());
  c.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  c.output = ss.str();
  fs::remove(log);
  return c;
}

class BagTools : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("btrf_bag_tools_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    btrf::SyntheticSceneOptions o;
    o.width = 160;
    o.height = 120;
    o.focal_px = 146.25;
    o.frames = kFrames;
    o.block = 4;
    scene_ = new btrf::SyntheticScene(o);
    scene_->writeFlatFolder((dir_ / "scene").string());
  }
  static void TearDownTestSuite() {
    fs::remove_all(dir_);
    delete scene_;
  }
  static fs::path dir_;
  static btrf::SyntheticScene* scene_;
};
fs::path BagTools::dir_;
btrf::SyntheticScene* BagTools::scene_ = nullptr;

TEST_F(BagTools, DatasetToBagWritesTopicsStampsAndGroundTruth) {
  const std::string bag_path = (dir_ / "scene.bag").string();
  const Command c = runTool("btrf_dataset_to_bag", "--dataset " + (dir_ / "scene").string() + " --out " + bag_path +
                                                       " --rate 10");
  ASSERT_EQ(c.status, 0) << c.output;
  rosbag::Bag bag(bag_path, rosbag::bagmode::Read);
  std::map<std::string, int> counts;
  std::vector<double> color_stamps;
  int tf_index = 0;
  for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
    ++counts[m.getTopic()];
    if (auto img = m.instantiate<sensor_msgs::Image>()) {
      EXPECT_EQ(img->header.frame_id, "camera_rgb_optical_frame");
      EXPECT_EQ(img->width, 160u);
      EXPECT_EQ(img->height, 120u);
      EXPECT_EQ(m.getTime(), img->header.stamp);
      if (m.getTopic() == "/camera/rgb/image_rect_color") {
        EXPECT_EQ(img->encoding, "bgr8");
        EXPECT_EQ(img->step, 160u * 3);
        color_stamps.push_back(img->header.stamp.toSec());
      } else {
        EXPECT_EQ(m.getTopic(), "/camera/depth_registered/image_raw");
        EXPECT_EQ(img->encoding, "16UC1");
        EXPECT_EQ(img->step, 160u * 2);
      }
    } else if (auto info = m.instantiate<sensor_msgs::CameraInfo>()) {
      EXPECT_DOUBLE_EQ(info->K[0], 146.25);
      EXPECT_DOUBLE_EQ(info->K[4], 146.25);
      EXPECT_DOUBLE_EQ(info->K[2], scene_->camera().cx);
      EXPECT_DOUBLE_EQ(info->K[5], scene_->camera().cy);
      EXPECT_EQ(info->header.frame_id, "camera_rgb_optical_frame");
    } else if (auto tf = m.instantiate<tf2_msgs::TFMessage>()) {
      ASSERT_EQ(tf->transforms.size(), 1u);
      const geometry_msgs::TransformStamped& t = tf->transforms[0];
      EXPECT_EQ(t.header.frame_id, "map_gt");
      EXPECT_EQ(t.child_frame_id, "camera_gt");
      const Eigen::Matrix4d truth = scene_->pose(tf_index++);
      EXPECT_NEAR(t.transform.translation.x, truth(0, 3), 1e-9);
      EXPECT_NEAR(t.transform.translation.z, truth(2, 3), 1e-9);
    }
  }
  EXPECT_EQ(counts["/camera/rgb/image_rect_color"], kFrames);
  EXPECT_EQ(counts["/camera/depth_registered/image_raw"], kFrames);
  EXPECT_EQ(counts["/camera/rgb/camera_info"], kFrames);
  EXPECT_EQ(counts["/tf"], kFrames);
  ASSERT_EQ(color_stamps.size(), size_t(kFrames));
  for (int i = 1; i < kFrames; ++i) EXPECT_NEAR(color_stamps[i] - color_stamps[i - 1], 0.1, 1e-6);
}

TEST_F(BagTools, DatasetToBagDepthIsMillimetresWithZeroInvalid) {
  const std::string bag_path = (dir_ / "depth.bag").string();
  ASSERT_EQ(runTool("btrf_dataset_to_bag", "--dataset " + (dir_ / "scene").string() + " --out " + bag_path).status, 0);
  rosbag::Bag bag(bag_path, rosbag::bagmode::Read);
  rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{"/camera/depth_registered/image_raw"}));
  const btrf::RgbdFrame f = scene_->render(0);
  auto img = view.begin()->instantiate<sensor_msgs::Image>();
  ASSERT_TRUE(img);
  const uint16_t* mm = reinterpret_cast<const uint16_t*>(img->data.data());
  int zeros = 0, valid = 0;
  for (int r = 0; r < 120; ++r)
    for (int c = 0; c < 160; ++c) {
      const float m = f.depth.at<float>(r, c);
      const uint16_t v = mm[r * 160 + c];
      if (!std::isfinite(m)) {
        EXPECT_EQ(v, 0);
        ++zeros;
      } else {
        EXPECT_NEAR(v, m * 1000.0, 1.0);
        ++valid;
      }
    }
  EXPECT_GT(valid, 160 * 120 / 2);
  EXPECT_GT(zeros, 0);
}

// 7-Scenes depth is not registered to colour: the bag carries it registered, as a driver's depth_registered topic
// does, with the colour camera's intrinsics and poses (the registration estimated by default, or given), and says so.
TEST_F(BagTools, DatasetToBagRegistersUnregisteredDepthAsADriverDoes) {
  const fs::path data = fs::path(BTRF_SHARED_DATA_DIR) / "7scenes-redkitchen";
  ASSERT_TRUE(fs::exists(data / "train.txt"))
      << data << " is missing: the shared data (../shared/data beside the repository, see README) is needed";
  const fs::path split = dir_ / "redkitchen_20.txt";
  {
    std::ofstream out(split);
    for (int i = 0; i < 500; i += 25) out << "frame-" << std::setw(6) << std::setfill('0') << i << "\n";
  }
  const std::string scene = " --dataset " + data.string() + " --split " + split.string();
  const auto infoAndDepth = [](const std::string& path, sensor_msgs::CameraInfo* info, sensor_msgs::Image* depth,
                               geometry_msgs::Transform* pose) {
    rosbag::Bag bag(path, rosbag::bagmode::Read);
    for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
      if (auto i = m.instantiate<sensor_msgs::CameraInfo>()) *info = *i;
      if (auto d = m.instantiate<sensor_msgs::Image>())
        if (m.getTopic() == "/camera/depth_registered/image_raw") *depth = *d;
      if (auto t = m.instantiate<tf2_msgs::TFMessage>()) *pose = t->transforms.at(0).transform;
    }
  };
  const std::string raw_bag = (dir_ / "raw.bag").string(), auto_bag = (dir_ / "auto.bag").string(),
                    given_bag = (dir_ / "given.bag").string();
  Command c = runTool("btrf_dataset_to_bag", scene + " --out " + raw_bag + " --register-depth none");
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_NE(c.output.find("depth as registered (--register-depth none)"), std::string::npos) << c.output;
  c = runTool("btrf_dataset_to_bag", scene + " --out " + auto_bag);
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_NE(c.output.find("depth registered to colour (estimated) (colour-from-depth"), std::string::npos) << c.output;
  c = runTool("btrf_dataset_to_bag", scene + " --out " + given_bag + " --register-depth -0.030,0,0 --fx 524 --fy 524");
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_NE(c.output.find("colour-from-depth -0.030,0.000,0.000 m), camera_info fx 524.0 fy 524.0"), std::string::npos)
      << c.output;
  sensor_msgs::CameraInfo raw_info, auto_info, given_info;
  sensor_msgs::Image raw_depth, auto_depth, given_depth;
  geometry_msgs::Transform raw_pose, auto_pose, given_pose;
  infoAndDepth(raw_bag, &raw_info, &raw_depth, &raw_pose);
  infoAndDepth(auto_bag, &auto_info, &auto_depth, &auto_pose);
  infoAndDepth(given_bag, &given_info, &given_depth, &given_pose);
  EXPECT_DOUBLE_EQ(raw_info.K[0], 585.0);  // the depth camera's (7-Scenes' depth-intrinsics.txt)
  EXPECT_GT(auto_info.K[0], 515.0);        // the colour camera's (redkitchen: about 525-535)
  EXPECT_LT(auto_info.K[0], 545.0);
  EXPECT_DOUBLE_EQ(given_info.K[0], 524.0);
  // The depth was warped: another image; the colour camera's pose is a few cm beside the depth camera's.
  ASSERT_EQ(raw_depth.data.size(), given_depth.data.size());
  EXPECT_NE(raw_depth.data, given_depth.data);
  const double moved = std::hypot(given_pose.translation.x - raw_pose.translation.x,
                                  given_pose.translation.y - raw_pose.translation.y,
                                  given_pose.translation.z - raw_pose.translation.z);
  EXPECT_NEAR(moved, 0.030, 0.002);
}

TEST_F(BagTools, DatasetToBagRefusesOverwriteAndBadInput) {
  const std::string bag_path = (dir_ / "exists.bag").string();
  const std::string scene = " --dataset " + (dir_ / "scene").string();
  ASSERT_EQ(runTool("btrf_dataset_to_bag", scene + " --out " + bag_path).status, 0);
  const auto size = fs::file_size(bag_path);
  Command c = runTool("btrf_dataset_to_bag", scene + " --out " + bag_path);
  EXPECT_EQ(c.status, 1);
  EXPECT_NE(c.output.find("--force"), std::string::npos) << c.output;
  EXPECT_EQ(fs::file_size(bag_path), size);
  EXPECT_EQ(runTool("btrf_dataset_to_bag", scene + " --out " + bag_path + " --force --rate 5").status, 0);
  for (const std::string& bad : {std::string(" --dataset /nonexistent/dir --out x.bag"), scene + " --out",
                                 scene + " --out " + (dir_ / "r.bag").string() + " --rate 0",
                                 scene + " --out " + (dir_ / "r.bag").string() + " --bogus 1",
                                 std::string(" --out ") + (dir_ / "r.bag").string(),
                                 scene + " --out /nonexistent/dir/r.bag"}) {
    c = runTool("btrf_dataset_to_bag", bad);
    EXPECT_EQ(c.status, 1) << bad;
    EXPECT_EQ(c.output.rfind("btrf_dataset_to_bag: error: ", 0), 0u) << bad << ": " << c.output;
    EXPECT_EQ(std::count(c.output.begin(), c.output.end(), '\n'), 1) << bad << ": " << c.output;
  }
  EXPECT_FALSE(fs::exists(dir_ / "r.bag"));
}

double jsonNumber(const std::string& json, const std::string& key) {
  std::smatch m;
  if (!std::regex_search(json, m, std::regex("\"" + key + "\": (-?[0-9.eE+-]+)"))) return std::nan("");
  return std::stod(m[1]);
}

// A recording: ground truth for 10 frames; results for 9 (one dropped): 7 exact, one 8 cm off, one failure.
TEST_F(BagTools, EvaluateBagMatchesResultsToGroundTruthByStamp) {
  const std::string rec = (dir_ / "rec.bag").string();
  {
    rosbag::Bag bag(rec, rosbag::bagmode::Write);
    for (int i = 0; i < 10; ++i) {
      const ros::Time stamp(1000.0 + i / 30.0);
      const Eigen::Matrix4d pose = scene_->pose(i);
      geometry_msgs::TransformStamped t;
      t.header.stamp = stamp;
      t.header.frame_id = "map_gt";
      t.child_frame_id = "camera_gt";
      t.transform = btrf::ros::transformToMsg(btrf::poseFromMatrix(pose));
      tf2_msgs::TFMessage tf;
      tf.transforms.push_back(t);
      bag.write("/tf", stamp, tf);
      if (i == 9) continue;  // dropped
      btrf_relocalization::RelocalizationResult r;
      r.header.stamp = stamp;
      r.header.frame_id = "map";
      r.success = i != 8;
      if (!r.success) r.failure_reason = "too few inliers";
      r.pose.pose.position.x = pose(0, 3) + (i == 7 ? 0.08 : 0.0);
      r.pose.pose.position.y = pose(1, 3);
      r.pose.pose.position.z = pose(2, 3);
      r.pose.pose.orientation = t.transform.rotation;
      r.latency_ms = 10.0 + i;  // 10..18
      bag.write("/relocalizer/result", stamp + ros::Duration(0.02), r);
    }
  }
  const std::string json = (dir_ / "rec.json").string(), csv = (dir_ / "rec.csv").string();
  const Command c = runTool("btrf_evaluate_bag", "--bag " + rec + " --json " + json + " --csv " + csv + " --plot " +
                                                     (dir_ / "rec.png").string());
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_NE(c.output.find("within 5 cm / 5 deg"), std::string::npos) << c.output;
  std::ifstream in(json);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(jsonNumber(text, "frames"), 9) << text;
  EXPECT_EQ(jsonNumber(text, "frames_dropped"), 1) << text;
  EXPECT_EQ(jsonNumber(text, "frames_without_pose"), 1) << text;
  EXPECT_EQ(jsonNumber(text, "wrong_accepted"), 0) << text;  // frame 7 is 8 cm off: not within 5 cm, not wrong
  EXPECT_NEAR(jsonNumber(text, "pct_5cm_5deg"), 700.0 / 9, 1e-3) << text;
  EXPECT_NEAR(jsonNumber(text, "pct_10cm_10deg"), 800.0 / 9, 1e-3) << text;
  EXPECT_NEAR(jsonNumber(text, "latency_ms_median"), 14.0, 1e-9) << text;
  EXPECT_NEAR(jsonNumber(text, "latency_ms_p95"), 18.0, 1e-9) << text;
  for (const char* key : {"median_translation_cm", "median_rotation_deg", "ms_per_frame_median", "max_leaves"})
    EXPECT_FALSE(std::isnan(jsonNumber(text, key))) << key << ": " << text;
  std::ifstream csv_in(csv);
  int lines = 0;
  for (std::string line; std::getline(csv_in, line);) ++lines;
  EXPECT_EQ(lines, 11);  // header + 10 frames, the dropped one included
  EXPECT_TRUE(fs::exists(dir_ / "rec.png"));
  EXPECT_TRUE(fs::exists(dir_ / "rec_error.png"));
  const Command bad = runTool("btrf_evaluate_bag", "--bag " + (dir_ / "missing.bag").string());
  EXPECT_EQ(bad.status, 1);
  EXPECT_EQ(bad.output.rfind("btrf_evaluate_bag: error: ", 0), 0u) << bad.output;
}

// A recording the package did not write: images at 30 Hz, the ground truth on tf (map -> odom at 10 Hz off the
// image clock, odom -> camera static) and the same trajectory as a TUM groundtruth.txt; results at the image
// stamps, exact but for frame 3 (8 cm off); frame 5 has no result; no tf sample (nor TUM line) in 100.6-100.9 s.
TEST_F(BagTools, EvaluateBagInterpolatesGroundTruthOfAnyRecording) {
  const std::string rec = (dir_ / "any_rec.bag").string();
  const std::string tum = (dir_ / "groundtruth.txt").string();
  auto truth = [](double t) {  // world_from_camera at t: moving 0.5 m/s along x, turning 10 deg/s about z
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = Eigen::AngleAxisd((t - 100.0) * 10.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ())
                                  .toRotationMatrix();
    m(0, 3) = 0.5 * (t - 100.0);
    m(1, 3) = 1.0;
    return m;
  };
  {
    rosbag::Bag bag(rec, rosbag::bagmode::Write);
    std::ofstream tum_out(tum);
    geometry_msgs::TransformStamped fixed;
    fixed.header.stamp = ros::Time(100.0);
    fixed.header.frame_id = "odom";
    fixed.child_frame_id = "camera";
    fixed.transform.rotation.w = 1.0;
    tf2_msgs::TFMessage statics;
    statics.transforms.push_back(fixed);
    bag.write("/tf_static", ros::Time(100.0), statics);
    for (int k = 0; k <= 12; ++k) {  // 100.0 .. 101.2 s at 10 Hz, 37 ms off the images; none in 100.65 .. 100.9
      const double t = 100.0 - 0.037 + 0.1 * k;
      if (t > 100.6 && t < 100.9) continue;
      geometry_msgs::TransformStamped s;
      s.header.stamp = ros::Time(t);
      s.header.frame_id = "map";
      s.child_frame_id = "odom";
      s.transform = btrf::ros::transformToMsg(btrf::poseFromMatrix(truth(t)));
      tf2_msgs::TFMessage m;
      m.transforms.push_back(s);
      bag.write("/tf", ros::Time(t), m);
      const Eigen::Quaterniond q(Eigen::Matrix3d(truth(t).topLeftCorner<3, 3>()));
      char line[256];
      std::snprintf(line, sizeof(line), "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t, truth(t)(0, 3),
                    truth(t)(1, 3), truth(t)(2, 3), q.x(), q.y(), q.z(), q.w());
      tum_out << line;
    }
    for (int i = 0; i < 30; ++i) {
      const ros::Time stamp(100.0 + i / 30.0);
      sensor_msgs::Image img;
      img.header.stamp = stamp;
      img.header.frame_id = "camera";
      img.width = img.height = 2;
      img.encoding = "rgb8";
      img.step = 6;
      img.data.assign(12, 0);
      bag.write("/camera/rgb/image_rect_color", stamp, img);
      if (i == 5) continue;  // dropped
      btrf_relocalization::RelocalizationResult r;
      r.header.stamp = stamp;
      r.success = true;
      const Eigen::Matrix4d pose = truth(stamp.toSec());
      const Eigen::Quaterniond q(Eigen::Matrix3d(pose.topLeftCorner<3, 3>()));
      r.pose.pose.position.x = pose(0, 3) + (i == 3 ? 0.08 : 0.0);
      r.pose.pose.position.y = pose(1, 3);
      r.pose.pose.orientation.x = q.x();
      r.pose.pose.orientation.y = q.y();
      r.pose.pose.orientation.z = q.z();
      r.pose.pose.orientation.w = q.w();
      bag.write("/relocalizer/result", stamp + ros::Duration(0.02), r);
      if (i < 10) {  // a SLAM that tracks frames 0-9 only, at the image stamps
        geometry_msgs::TransformStamped slam;
        slam.header.stamp = stamp;
        slam.header.frame_id = "slam_map";
        slam.child_frame_id = "slam_camera";
        slam.transform.rotation.w = 1.0;
        tf2_msgs::TFMessage m;
        m.transforms.push_back(slam);
        bag.write("/tf", stamp, m);
      }
    }
  }
  // Frames 0-16 and 29 lie between samples 0.1 s apart; frames 17-28 between 100.563 and 100.963 s (0.4 s, over
  // --gt-max-gap): no ground truth.
  for (const std::string gt : {std::string(" --gt-parent map --gt-child camera"), " --tum " + tum}) {
    const std::string json = (dir_ / "any_rec.json").string();
    const Command c = runTool("btrf_evaluate_bag", "--bag " + rec + gt +
                                                       " --gt-image-topic /camera/rgb/image_rect_color --json " + json);
    ASSERT_EQ(c.status, 0) << c.output;
    EXPECT_NE(c.output.find("images without ground truth at their stamp: 12"), std::string::npos) << c.output;
    std::ifstream in(json);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(jsonNumber(text, "frames_ground_truth"), 18) << gt << ": " << text;
    EXPECT_EQ(jsonNumber(text, "frames_without_ground_truth"), 12) << gt << ": " << text;
    EXPECT_EQ(jsonNumber(text, "frames_dropped"), 1) << gt << ": " << text;
    EXPECT_EQ(jsonNumber(text, "frames"), 17) << gt << ": " << text;
    // Interpolated, the exact results are within a millimetre; only frame 3 is off.
    EXPECT_NEAR(jsonNumber(text, "pct_5cm_5deg"), 1600.0 / 17, 1e-3) << gt << ": " << text;
    EXPECT_LT(jsonNumber(text, "median_translation_cm"), 0.1) << gt << ": " << text;
  }
  // The lost frames (no SLAM pose: 10-16 and 29 of those with ground truth) summarized apart.
  {
    const std::string json = (dir_ / "any_rec_lost.json").string();
    const Command c = runTool("btrf_evaluate_bag", "--bag " + rec + " --tum " + tum +
                                                       " --gt-image-topic /camera/rgb/image_rect_color" +
                                                       " --slam-parent slam_map --slam-child slam_camera --json " + json);
    ASSERT_EQ(c.status, 0) << c.output;
    EXPECT_NE(c.output.find("without (lost): 8"), std::string::npos) << c.output;
    std::ifstream in(json);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(jsonNumber(text, "frames_learned"), 10) << text;
    EXPECT_EQ(jsonNumber(text, "frames_lost"), 8) << text;
    EXPECT_EQ(jsonNumber(text, "frames_lost_evaluated"), 8) << text;
    EXPECT_NEAR(jsonNumber(text, "pct_5cm_5deg_lost"), 100.0, 1e-9) << text;  // frame 3 (8 cm off) was tracked
    EXPECT_NEAR(jsonNumber(text, "pct_5cm_5deg"), 1600.0 / 17, 1e-3) << text;
    EXPECT_LT(jsonNumber(text, "median_translation_cm_lost"), 0.1) << text;
    EXPECT_EQ(runTool("btrf_evaluate_bag", "--bag " + rec + " --slam-parent slam_map").status, 1);
  }
  // Without --gt-image-topic the frames are the tf messages map -> camera themselves: there are none (the chain is
  // map -> odom -> camera), which is an error that says so.
  const Command none = runTool("btrf_evaluate_bag", "--bag " + rec + " --gt-parent map --gt-child camera");
  EXPECT_EQ(none.status, 1) << none.output;
  EXPECT_NE(none.output.find("no ground truth map -> camera"), std::string::npos) << none.output;
  const Command no_topic = runTool("btrf_evaluate_bag", "--bag " + rec + " --tum " + tum + " --gt-image-topic /x");
  EXPECT_EQ(no_topic.status, 1);
  EXPECT_NE(no_topic.output.find("no image on /x"), std::string::npos) << no_topic.output;
}

// tf samples of a SLAM that tracks from 10.0 to 11.0 s (map -> odom moving 1 m/s along x, 10 Hz), loses tracking,
// and tracks again from 12.0 to 13.0 s; odom -> camera is static.
void writeTfBag(const std::string& path) {
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  auto sample = [](double t, const std::string& parent, const std::string& child, double x, double y) {
    geometry_msgs::TransformStamped s;
    s.header.stamp = ::ros::Time(t);
    s.header.frame_id = parent;
    s.child_frame_id = child;
    s.transform.translation.x = x;
    s.transform.translation.y = y;
    s.transform.rotation.w = 1.0;
    tf2_msgs::TFMessage m;
    m.transforms.push_back(s);
    return m;
  };
  bag.write("/tf_static", ::ros::Time(10.0), sample(10.0, "odom", "camera", 0.0, 1.0));
  for (int k = 0; k <= 10; ++k) {
    const double a = 10.0 + 0.1 * k, b = 12.0 + 0.1 * k;
    bag.write("/tf", ::ros::Time(a), sample(a, "map", "odom", a - 10.0, 0.0));
    bag.write("/tf", ::ros::Time(b), sample(b, "map", "odom", b - 10.0, 0.0));
  }
  bag.close();
}

TEST_F(BagTools, BagTfInterpolatesAtTheStampAndRefusesGapsAndExtrapolation) {
  const std::string path = (dir_ / "tf.bag").string();
  writeTfBag(path);
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  const btrf::bag::BagTf tf(bag);
  EXPECT_EQ(tf.transforms(), 23u);
  btrf::bag::BagTf::Status status;
  std::string why;
  // Between two samples: interpolated, not the nearest sample (10.5 or 10.6).
  const auto mid = tf.lookup("map", "camera", ::ros::Time(10.57), 0.25, &status, &why);
  ASSERT_TRUE(mid) << why;
  EXPECT_EQ(status, btrf::bag::BagTf::Status::Ok);
  EXPECT_NEAR((*mid)(0, 3), 0.57, 1e-6);
  EXPECT_NEAR((*mid)(1, 3), 1.0, 1e-9);
  // Exactly on a sample, and on the first one.
  ASSERT_TRUE(tf.lookup("map", "camera", ::ros::Time(12.3), 0.25, &status));
  ASSERT_TRUE(tf.lookup("map", "camera", ::ros::Time(10.0), 0.25, &status));
  // Across the lost stretch (samples 11.0 and 12.0): a gap, unless the caller allows a second.
  EXPECT_FALSE(tf.lookup("map", "camera", ::ros::Time(11.5), 0.25, &status, &why));
  EXPECT_EQ(status, btrf::bag::BagTf::Status::Gap) << why;
  const auto wide = tf.lookup("map", "camera", ::ros::Time(11.5), 1.5, &status);
  ASSERT_TRUE(wide);
  EXPECT_NEAR((*wide)(0, 3), 1.5, 1e-6);
  // Before the first and after the last sample.
  EXPECT_FALSE(tf.lookup("map", "camera", ::ros::Time(9.9), 0.25, &status));
  EXPECT_EQ(status, btrf::bag::BagTf::Status::Extrapolated);
  EXPECT_FALSE(tf.lookup("map", "camera", ::ros::Time(13.05), 0.25, &status));
  EXPECT_EQ(status, btrf::bag::BagTf::Status::Extrapolated);
  // A frame that is not on tf.
  EXPECT_FALSE(tf.lookup("map", "base_link", ::ros::Time(10.5), 0.25, &status, &why));
  EXPECT_EQ(status, btrf::bag::BagTf::Status::NoChain);
  EXPECT_FALSE(why.empty());
}

TEST_F(BagTools, BagToDatasetWritesEveryPosedFrameAndKeepsAnExistingFolder) {
  const std::string bag_path = (dir_ / "to_dataset.bag").string();
  ASSERT_EQ(runTool("btrf_dataset_to_bag", "--dataset " + (dir_ / "scene").string() + " --out " + bag_path).status, 0);
  const std::string out = (dir_ / "from_bag").string();
  const std::string args = "--bag " + bag_path + " --out " + out + " --map-frame map_gt --camera-frame camera_gt" +
                           " --keyframe-distance 0 --keyframe-angle 0";
  const Command c = runTool("btrf_bag_to_dataset", args);
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_NE(c.output.find(std::to_string(kFrames) + " frames of " + std::to_string(kFrames) + " images"),
            std::string::npos)
      << c.output;
  EXPECT_NE(c.output.find("keyframes"), std::string::npos) << c.output;  // the summary on stderr
  for (int i = 0; i < kFrames; ++i) {
    char stem[32];
    std::snprintf(stem, sizeof(stem), "frame-%06d", i);
    ASSERT_TRUE(fs::exists(fs::path(out) / (std::string(stem) + ".color.png"))) << stem;
    ASSERT_TRUE(fs::exists(fs::path(out) / (std::string(stem) + ".depth.png"))) << stem;
    std::ifstream pose_in(fs::path(out) / (std::string(stem) + ".pose.txt"));
    Eigen::Matrix4d pose;
    for (int r = 0; r < 4; ++r)
      for (int k = 0; k < 4; ++k) ASSERT_TRUE(pose_in >> pose(r, k)) << stem;
    EXPECT_LT((pose - scene_->pose(i)).cwiseAbs().maxCoeff(), 1e-6) << stem;
  }
  EXPECT_TRUE(fs::exists(fs::path(out) / "camera-intrinsics.txt"));
  EXPECT_TRUE(fs::exists(fs::path(out) / "timestamps.txt"));
  // Keyframes by motion keep fewer frames.
  const Command kf = runTool("btrf_bag_to_dataset", "--bag " + bag_path + " --out " + (dir_ / "kf").string() +
                                                       " --map-frame map_gt --camera-frame camera_gt" +
                                                       " --keyframe-distance 100 --keyframe-angle 180");
  ASSERT_EQ(kf.status, 0) << kf.output;
  EXPECT_NE(kf.output.find("1 frames of " + std::to_string(kFrames) + " images"), std::string::npos) << kf.output;
  // A second run refuses to replace the folder; what was there is untouched.
  std::ofstream(fs::path(out) / "mine.txt") << "keep";
  const Command again = runTool("btrf_bag_to_dataset", args);
  EXPECT_EQ(again.status, 1);
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  EXPECT_TRUE(fs::exists(fs::path(out) / "mine.txt"));
  // Wrong frames or topics: a clear error that names them, never a crash.
  const Command no_chain = runTool("btrf_bag_to_dataset", "--bag " + bag_path + " --out " + (dir_ / "x").string());
  EXPECT_EQ(no_chain.status, 1);
  EXPECT_NE(no_chain.output.find("map"), std::string::npos) << no_chain.output;
  EXPECT_FALSE(fs::exists(dir_ / "x"));
  const Command no_topic = runTool("btrf_bag_to_dataset", "--bag " + bag_path + " --out " + (dir_ / "y").string() +
                                                              " --rgb-topic /nothing/here");
  EXPECT_EQ(no_topic.status, 1);
  EXPECT_NE(no_topic.output.find("/nothing/here"), std::string::npos) << no_topic.output;
}

// A bag recorded while another bag played (or on a machine whose clock is not the camera's): bag times years
// from the header stamps, each depth image received 4 ms after its colour image (camera_info 1 ms before it). Every frame still pairs with
// its depth (the reader once compared the bag time with the stamp, and resolved each colour image at once).
TEST_F(BagTools, BagToDatasetPairsDepthWhenBagTimesAreFarFromTheStamps) {
  const std::string original = (dir_ / "stamps_original.bag").string();
  ASSERT_EQ(runTool("btrf_dataset_to_bag", "--dataset " + (dir_ / "scene").string() + " --out " + original).status, 0);
  const std::string rerecorded = (dir_ / "stamps_rerecorded.bag").string();
  {
    rosbag::Bag in(original, rosbag::bagmode::Read);
    rosbag::Bag out(rerecorded, rosbag::bagmode::Write);
    const ros::Duration offset(1e8);  // about three years
    for (const rosbag::MessageInstance& m : rosbag::View(in)) {
      const bool depth = m.getTopic().find("depth") != std::string::npos;
      const bool info = m.getTopic().find("camera_info") != std::string::npos;
      const ros::Duration after(depth ? 0.004 : info ? -0.001 : 0.0);  // camera_info, colour, depth
      out.write(m.getTopic(), m.getTime() + offset + after, m, m.getConnectionHeader());
    }
  }
  const Command c = runTool("btrf_bag_to_dataset", "--bag " + rerecorded + " --out " + (dir_ / "rerecorded").string() +
                                                       " --map-frame map_gt --camera-frame camera_gt" +
                                                       " --keyframe-distance 0 --keyframe-angle 0");
  ASSERT_EQ(c.status, 0) << c.output;
  EXPECT_NE(c.output.find(std::to_string(kFrames) + " frames of " + std::to_string(kFrames) + " images"),
            std::string::npos)
      << c.output;
  EXPECT_NE(c.output.find("no depth image near:     0"), std::string::npos) << c.output;
}

}  // namespace
