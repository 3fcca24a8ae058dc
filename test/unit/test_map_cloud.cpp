// Tests of the map cloud (include/btrf/map/map_cloud.h): world points from depth and pose, the voxel filter,
// PCD round trip, the map path of a model, bad input.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "btrf/error.h"
#include "btrf/map/map_cloud.h"
#include "btrf/synthetic/synthetic.h"

namespace {

namespace fs = std::filesystem;

btrf::SyntheticScene smallScene() {
  btrf::SyntheticSceneOptions o;
  o.width = 160;
  o.height = 120;
  o.frames = 6;
  o.block = 3;
  return btrf::SyntheticScene(o);
}

TEST(MapCloud, PointsAreTheFramesDepthInTheWorldFrameOnePerVoxel) {
  const btrf::SyntheticScene scene = smallScene();
  btrf::MapCloudOptions o;
  o.voxel_m = 0.01;
  o.pixel_stride = 1;
  btrf::MapCloudBuilder builder(o);
  const btrf::RgbdFrame f = scene.render(0);
  builder.add(f, f.world_from_camera);
  const btrf::MapCloud one = builder.cloud();
  ASSERT_GT(one.size(), 100u);
  int valid = 0;
  for (int v = 0; v < f.depth.rows; ++v)
    for (int u = 0; u < f.depth.cols; ++u) valid += f.depth.at<float>(v, u) > 0.f;
  EXPECT_LT(one.size(), static_cast<size_t>(valid));  // the filter merged pixels
  // Every point is a centroid of world points of this frame: it reprojects into the image at a depth near the
  // frame's there (a voxel is 1 cm; centroids sit within it, but those of voxels across a depth edge reproject
  // onto either side).
  const Eigen::Matrix4d camera_from_world = f.world_from_camera.inverse();
  std::vector<double> differences;
  int checked = 0;
  for (const pcl::PointXYZRGB& p : one) {
    const Eigen::Vector4d c = camera_from_world * Eigen::Vector4d(p.x, p.y, p.z, 1.0);
    const int u = static_cast<int>(std::lround(f.camera.fx * c.x() / c.z() + f.camera.cx));
    const int v = static_cast<int>(std::lround(f.camera.fy * c.y() / c.z() + f.camera.cy));
    if (u < 0 || v < 0 || u >= f.depth.cols || v >= f.depth.rows) continue;
    ++checked;
    if (f.depth.at<float>(v, u) > 0.f) differences.push_back(std::abs(f.depth.at<float>(v, u) - c.z()));
  }
  EXPECT_GT(checked, static_cast<int>(one.size()) * 9 / 10);
  ASSERT_FALSE(differences.empty());
  std::nth_element(differences.begin(), differences.begin() + differences.size() / 2, differences.end());
  EXPECT_LT(differences[differences.size() / 2], 0.01);
  // More frames of the same room: more points, fewer than pixels; coarser voxels, far fewer.
  btrf::MapCloudOptions coarse = o;
  coarse.voxel_m = 0.1;
  btrf::MapCloudBuilder coarse_builder(coarse);
  coarse_builder.add(f, f.world_from_camera);
  for (int i = 1; i < 6; ++i) {
    builder.add(scene.render(i), scene.pose(i));
    coarse_builder.add(scene.render(i), scene.pose(i));
  }
  EXPECT_EQ(builder.frames(), 6);
  const btrf::MapCloud all = builder.cloud();
  EXPECT_GE(all.size(), one.size());
  EXPECT_LT(all.size(), static_cast<size_t>(6 * valid));
  EXPECT_LT(coarse_builder.cloud().size() * 10, all.size());
  EXPECT_EQ(all.width, all.size());
  EXPECT_EQ(all.height, 1u);
}

TEST(MapCloud, PcdRoundTripAndTheModelsMapPath) {
  const btrf::SyntheticScene scene = smallScene();
  btrf::MapCloudBuilder builder;
  builder.add(scene.render(2), scene.pose(2));
  const btrf::MapCloud cloud = builder.cloud();
  const fs::path dir = fs::path(testing::TempDir()) / ("btrf_map_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "scene.map.pcd").string();
  btrf::saveMapCloud(path, cloud);
  EXPECT_FALSE(fs::exists(path + ".partial"));
  const btrf::MapCloud back = btrf::loadMapCloud(path);
  ASSERT_EQ(back.size(), cloud.size());
  EXPECT_EQ(back[7].x, cloud[7].x);
  EXPECT_EQ(back[7].rgba & 0xffffffu, cloud[7].rgba & 0xffffffu);
  EXPECT_EQ(back[7].r, cloud[7].r);
  EXPECT_EQ(btrf::mapPathFor("/a/b/scene.btrf"), "/a/b/scene.map.pcd");
  EXPECT_EQ(btrf::mapPathFor("model"), "model.map.pcd");
  // Bad files: a clear error naming them.
  std::ofstream(dir / "corrupt.pcd") << "# .PCD v0.7\nFIELDS x y\nSIZE 4\nnot a pcd file\n";
  for (const std::string& bad : {(dir / "corrupt.pcd").string(), (dir / "missing.pcd").string()}) {
    try {
      btrf::loadMapCloud(bad);
      ADD_FAILURE() << bad << " was read";
    } catch (const btrf::Error& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(btrf::saveMapCloud((dir / "empty.pcd").string(), btrf::MapCloud()), btrf::Error);
  fs::remove_all(dir);
}

TEST(MapCloud, BadOptionsFramesAndPosesAreErrors) {
  btrf::MapCloudOptions o;
  o.voxel_m = 0.0;
  EXPECT_THROW(btrf::MapCloudBuilder{o}, btrf::Error);
  o = {};
  o.pixel_stride = 0;
  EXPECT_THROW(btrf::MapCloudBuilder{o}, btrf::Error);
  btrf::MapCloudBuilder builder;
  const btrf::SyntheticScene scene = smallScene();
  btrf::RgbdFrame f = scene.render(0);
  Eigen::Matrix4d bad = f.world_from_camera;
  bad(0, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(builder.add(f, bad), btrf::Error);
  f.depth = cv::Mat();
  EXPECT_THROW(builder.add(f, scene.pose(0)), btrf::Error);
  EXPECT_TRUE(builder.cloud().empty());
}

}  // namespace
