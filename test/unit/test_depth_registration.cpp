// Depth registered to colour (btrf/geometry/depth_registration.h): the warp, the pose move, the estimate from
// images alone, and the dataset option.
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/geometry/depth_registration.h"

namespace fs = std::filesystem;

namespace {

using btrf::CameraModel;
using btrf::DepthRegistration;

CameraModel camera(double f, int w, int h) {
  CameraModel c;
  c.fx = c.fy = f;
  c.cx = w / 2.0;
  c.cy = h / 2.0;
  c.width = w;
  c.height = h;
  return c;
}

// Fronto-parallel rectangles in the depth camera's frame, in front of a wall.
struct Rect {
  double x0, x1, y0, y1, z;
  int grey;
};

struct Scene {
  std::vector<Rect> rects;
  double wall_z = 3.5;
  // Nearest surface along the ray from `origin` (depth frame) through `dir` (z = 1): depth and grey level.
  std::pair<double, int> cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const {
    std::pair<double, int> hit{wall_z, 30};
    for (const Rect& r : rects) {
      const double s = r.z - origin.z();
      const Eigen::Vector3d p = origin + s * dir;
      if (s > 0 && r.z < hit.first && p.x() >= r.x0 && p.x() < r.x1 && p.y() >= r.y0 && p.y() < r.y1)
        hit = {r.z, r.grey};
    }
    return hit;
  }
};

// The depth image seen by `dc` and the colour image seen by `cc` at colour_from_depth t.
void render(const Scene& s, const CameraModel& dc, const CameraModel& cc, const Eigen::Vector3d& t, cv::Mat* depth,
            cv::Mat* colour) {
  *depth = cv::Mat(dc.height, dc.width, CV_32FC1);
  for (int v = 0; v < dc.height; ++v)
    for (int u = 0; u < dc.width; ++u)
      depth->at<float>(v, u) =
          static_cast<float>(s.cast(Eigen::Vector3d::Zero(), {(u - dc.cx) / dc.fx, (v - dc.cy) / dc.fy, 1.0}).first);
  *colour = cv::Mat(cc.height, cc.width, CV_8UC3);
  for (int v = 0; v < cc.height; ++v)
    for (int u = 0; u < cc.width; ++u) {
      const int g = s.cast(-t, {(u - cc.cx) / cc.fx, (v - cc.cy) / cc.fy, 1.0}).second;
      colour->at<cv::Vec3b>(v, u) = cv::Vec3b(g, g, g);
    }
}

}  // namespace

TEST(DepthRegistration, ABoxMovesByTheBaselineOverItsDepthAndLeavesAShadow) {
  DepthRegistration r{camera(146.25, 160, 120), camera(132.5, 160, 120), {-0.03, 0.0, 0.0}};
  Scene s;
  s.wall_z = 2.0;
  // A box at 1 m covering depth pixels 70-89 x 50-69.
  s.rects.push_back({-10.0 / 146.25, 10.0 / 146.25, -10.0 / 146.25, 10.0 / 146.25, 1.0, 200});
  cv::Mat depth, colour;
  render(s, r.depth_camera, r.colour_camera, r.colour_from_depth, &depth, &colour);
  const cv::Mat reg = btrf::registerDepth(depth, r);
  ASSERT_EQ(reg.type(), CV_32FC1);
  ASSERT_EQ(reg.size(), cv::Size(160, 120));
  // The box's centre lands at 80 - 132.5 x 0.03 / 1 = 76.0; the wall beside it moves by 2 px only, so the
  // colour pixels just right of the box see no depth (the occlusion shadow).
  EXPECT_FLOAT_EQ(reg.at<float>(60, 76), 1.0f);
  EXPECT_FLOAT_EQ(reg.at<float>(60, 72), 1.0f);
  EXPECT_TRUE(std::isnan(reg.at<float>(60, 86)));
  EXPECT_FLOAT_EQ(reg.at<float>(60, 90), 2.0f);
  EXPECT_FLOAT_EQ(reg.at<float>(60, 20), 2.0f);
  // Registered depth agrees with the colour image: every colour pixel of the box has the box's depth.
  int agree = 0, box = 0;
  for (int v = 0; v < 120; ++v)
    for (int u = 0; u < 160; ++u)
      if (colour.at<cv::Vec3b>(v, u)[0] == 200) {
        ++box;
        agree += reg.at<float>(v, u) == 1.0f;
      }
  EXPECT_GT(box, 250);
  EXPECT_GE(agree, box - 2 * 20);  // all but the box's rims
  // Invalid depth lands nowhere; the input is not touched.
  depth.colRange(70, 90).setTo(std::numeric_limits<float>::quiet_NaN());
  const cv::Mat copy = depth.clone();
  const cv::Mat without_box = btrf::registerDepth(depth, r);
  EXPECT_TRUE(std::isnan(without_box.at<float>(60, 76)));
  EXPECT_EQ(std::memcmp(copy.data, depth.data, depth.total() * depth.elemSize()), 0);
}

TEST(DepthRegistration, BadInputIsAnError) {
  DepthRegistration r{camera(146.25, 160, 120), camera(132.5, 160, 120), {-0.03, 0.0, 0.0}};
  EXPECT_THROW(btrf::registerDepth(cv::Mat(120, 160, CV_16UC1, cv::Scalar(1000)), r), btrf::Error);
  EXPECT_THROW(btrf::registerDepth(cv::Mat(100, 160, CV_32FC1, cv::Scalar(1.0)), r), btrf::Error);
  r.colour_from_depth.x() = std::nan("");
  EXPECT_THROW(btrf::registerDepth(cv::Mat(120, 160, CV_32FC1, cv::Scalar(1.0)), r), btrf::Error);
  r.colour_from_depth = {2.0, 0.0, 0.0};
  EXPECT_THROW(r.validate(), btrf::Error);
  EXPECT_THROW(btrf::estimateDepthRegistration({}, {}, camera(146.25, 160, 120)), btrf::Error);
  // A flat wall has no depth edge to align.
  const std::vector<cv::Mat> grey(2, cv::Mat(120, 160, CV_8UC3, cv::Scalar(90, 90, 90)));
  const std::vector<cv::Mat> wall(2, cv::Mat(120, 160, CV_32FC1, cv::Scalar(2.0)));
  EXPECT_THROW(btrf::estimateDepthRegistration(grey, wall, camera(146.25, 160, 120)), btrf::Error);
}

TEST(DepthRegistration, TheColourPoseIsTheDepthPoseMovedByTheTranslation) {
  const DepthRegistration r{camera(585, 640, 480), camera(530, 640, 480), {-0.033, -0.002, 0.0}};
  Eigen::Matrix4d world_from_depth = Eigen::Matrix4d::Identity();
  world_from_depth.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 1.0, 0.3).normalized()).matrix();
  world_from_depth.topRightCorner<3, 1>() = Eigen::Vector3d(1.0, -2.0, 0.5);
  const Eigen::Matrix4d world_from_colour = btrf::colourPoseFromDepthPose(world_from_depth, r);
  // A world point has colour-frame coordinates = depth-frame coordinates + t.
  const Eigen::Vector4d p_world(0.3, 0.9, 2.2, 1.0);
  const Eigen::Vector4d in_depth = world_from_depth.inverse() * p_world;
  const Eigen::Vector4d in_colour = world_from_colour.inverse() * p_world;
  EXPECT_LT((in_colour.head<3>() - in_depth.head<3>() - r.colour_from_depth).norm(), 1e-12);
  EXPECT_LT((world_from_colour.topLeftCorner<3, 3>() - world_from_depth.topLeftCorner<3, 3>()).norm(), 1e-12);
}

TEST(DepthRegistration, TheEstimateFindsTheFocalLengthAndTheTranslationOfRenderedFrames) {
  const CameraModel dc = camera(292.5, 320, 240), cc = camera(265.0, 320, 240);
  const Eigen::Vector3d t(-0.03, -0.008, 0.0);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> centre(-0.7, 0.7), size(0.1, 0.35), depth(0.8, 2.8);
  std::vector<cv::Mat> colours, depths;
  for (int f = 0; f < 4; ++f) {
    Scene s;
    for (int k = 0; k < 6; ++k) {
      const double z = depth(rng), x = centre(rng) * z / 1.6, y = centre(rng) * z / 2.2, h = size(rng) * z;
      s.rects.push_back({x - h, x + h, y - h, y + h, z, 60 + 30 * k});
    }
    cv::Mat d, c;
    render(s, dc, cc, t, &d, &c);
    depths.push_back(d);
    colours.push_back(c);
  }
  const btrf::DepthRegistrationEstimate e = btrf::estimateDepthRegistration(colours, depths, dc);
  EXPECT_EQ(e.frames, 4);
  EXPECT_GT(e.edge_pixels, 1000);
  EXPECT_NEAR(e.fx, 265.0, 3.0);
  EXPECT_NEAR(e.colour_from_depth.x(), t.x(), 0.004);
  EXPECT_NEAR(e.colour_from_depth.y(), t.y(), 0.004);
  EXPECT_EQ(e.colour_from_depth.z(), 0.0);
  EXPECT_GT(e.score, e.score_same_pixel + 0.05);
}

TEST(DepthRegistration, ADatasetRegistersItsDepthAndMovesItsPosesToTheColourCamera) {
  const fs::path dir = fs::temp_directory_path() / ("btrf_registration_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const CameraModel dc = camera(146.25, 160, 120), cc = camera(132.5, 160, 120);
  const Eigen::Vector3d t(-0.03, 0.0, 0.0);
  Scene s;
  s.wall_z = 2.0;
  s.rects.push_back({-10.0 / 146.25, 10.0 / 146.25, -10.0 / 146.25, 10.0 / 146.25, 1.0, 200});
  cv::Mat depth, colour;
  render(s, dc, cc, t, &depth, &colour);
  cv::Mat mm;
  depth.convertTo(mm, CV_16UC1, 1000.0);
  cv::imwrite((dir / "frame-000000.depth.png").string(), mm);
  cv::imwrite((dir / "frame-000000.color.png").string(), colour);
  std::ofstream(dir / "frame-000000.pose.txt") << "1 0 0 0.5\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  std::ofstream(dir / "depth-intrinsics.txt") << "146.25 0 80\n0 146.25 60\n0 0 1\n";
  btrf::DatasetOptions o;
  o.intrinsics.fx = o.intrinsics.fy = 132.5;
  o.register_depth = t;
  const btrf::Dataset d = btrf::openDataset(dir.string(), o);
  ASSERT_TRUE(d.registration.has_value());
  EXPECT_EQ(d.registration->depth_camera.fx, 146.25);
  EXPECT_EQ(d.camera.fx, 132.5);
  const btrf::RgbdFrame f = d.load(0);
  EXPECT_EQ(f.camera.fx, 132.5);
  EXPECT_NEAR(f.world_from_camera(0, 3), 0.53, 1e-12);  // the colour centre is 3 cm to the right
  EXPECT_FLOAT_EQ(f.depth.at<float>(60, 76), 1.0f);     // as registerDepth gives it
  EXPECT_TRUE(std::isnan(f.depth.at<float>(60, 86)));
  // A folder with both intrinsics files: the depth camera is depth-intrinsics.txt's, the colour camera
  // camera-intrinsics.txt's (which the reader takes first).
  std::ofstream(dir / "camera-intrinsics.txt") << "132.5 0 80\n0 132.5 60\n0 0 1\n";
  btrf::DatasetOptions both;
  both.register_depth = t;
  const btrf::Dataset d2 = btrf::openDataset(dir.string(), both);
  EXPECT_EQ(d2.registration->depth_camera.fx, 146.25);
  EXPECT_EQ(d2.camera.fx, 132.5);
  EXPECT_FLOAT_EQ(d2.load(0).depth.at<float>(60, 76), 1.0f);
  fs::remove(dir / "camera-intrinsics.txt");
  // Without the option the frame is as stored.
  const btrf::RgbdFrame raw = btrf::openDataset(dir.string()).load(0);
  EXPECT_EQ(raw.world_from_camera(0, 3), 0.5);
  EXPECT_FLOAT_EQ(raw.depth.at<float>(60, 86), 1.0f);
  fs::remove_all(dir);
}
