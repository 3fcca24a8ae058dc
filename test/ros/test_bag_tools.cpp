// btrf_dataset_to_bag and btrf_evaluate_bag (offline) without a master: a tiny synthetic flat folder into a
// bag, read back with rosbag::View; a hand-made recording of results evaluated against its ground truth.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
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

}  // namespace
