// The refinement against the scene's map (map/map_refinement.h): a corner of three planes seen by a camera, the
// pose started a few centimetres off.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <Eigen/Geometry>

#include "btrf/error.h"
#include "btrf/map/map_refinement.h"

namespace btrf {
namespace {

// Back wall z = 2, left wall x = -0.8, floor y = 0.6 (camera frame at the identity pose, y down).
double cornerDepthAlongRay(const Eigen::Vector3d& d) {
  double t = 2.0 / d.z();
  if (d.x() < 0.0) t = std::min(t, -0.8 / d.x());
  if (d.y() > 0.0) t = std::min(t, 0.6 / d.y());
  return t * d.z();  // depth along the optical axis
}

cv::Mat cornerDepthForMapRefinement(const CameraModel& camera) {
  cv::Mat depth(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u)
      depth.at<float>(v, u) =
          static_cast<float>(cornerDepthAlongRay({(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0}));
  return depth;
}

MapCloud cornerMapForMapRefinement() {
  MapCloud cloud;
  auto add = [&](double x, double y, double z) {
    pcl::PointXYZRGB p;
    p.x = static_cast<float>(x);
    p.y = static_cast<float>(y);
    p.z = static_cast<float>(z);
    cloud.push_back(p);
  };
  for (double a = -1.5; a <= 2.0; a += 0.02)
    for (double b = -1.5; b <= 2.0; b += 0.02) {
      if (a >= -0.8 && a <= 1.5 && b <= 0.6) add(a, b, 2.0);  // back wall
      if (b <= 0.6 && a >= 0.0) add(-0.8, b, a);              // left wall (a: z)
      if (a >= -0.8 && a <= 1.5 && b >= 0.0) add(a, 0.6, b);  // floor (b: z)
    }
  return cloud;
}

CameraModel cornerCamera() {
  CameraModel c;
  c.fx = c.fy = 160.0;
  c.cx = 80.0;
  c.cy = 60.0;
  c.width = 160;
  c.height = 120;
  return c;
}

Pose offsetPose() {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(0.5 * M_PI / 180.0, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
  p.translation() = Eigen::Vector3d(0.015, -0.01, 0.012);  // 2.2 cm
  return p;
}

TEST(MapRefinement, PullsAPoseOntoTheMapsSurfaces) {
  const MapRefiner refiner(cornerMapForMapRefinement());
  EXPECT_GT(refiner.size(), 1000u);
  const CameraModel camera = cornerCamera();
  const cv::Mat depth = cornerDepthForMapRefinement(camera);
  MapRefinementOptions o;
  o.pixel_stride = 2;
  o.iterations = 20;
  o.prior_weight = 1e-3;  // a weak prior: the three planes pin all six degrees of freedom
  Pose pose = offsetPose();
  const MapRefinementOutcome out = refiner.refine(depth, camera, Covariance6d::Identity() * 1e-4, o, &pose, 1);
  EXPECT_TRUE(out.applied);
  EXPECT_GT(out.points, 1000);
  EXPECT_LT(pose.translation().norm(), 0.004) << "started 2.2 cm off";
  EXPECT_LT(Eigen::AngleAxisd(pose.linear()).angle() * 180.0 / M_PI, 0.15) << "started 0.5 deg off";
  EXPECT_NEAR(out.shift_m, offsetPose().translation().norm(), 0.005);
}

TEST(MapRefinement, AStrongPriorKeepsThePose) {
  const MapRefiner refiner(cornerMapForMapRefinement());
  const CameraModel camera = cornerCamera();
  MapRefinementOptions o;
  o.prior_weight = 1e6;
  Pose pose = offsetPose();
  refiner.refine(cornerDepthForMapRefinement(camera), camera, Covariance6d::Identity() * 1e-6, o, &pose, 1);
  EXPECT_LT((pose.translation() - offsetPose().translation()).norm(), 0.002);
}

TEST(MapRefinement, FarFromTheMapOrWithoutDepthThePoseStays) {
  const MapRefiner refiner(cornerMapForMapRefinement());
  const CameraModel camera = cornerCamera();
  const MapRefinementOptions o;
  Pose far = Pose::Identity();
  far.translation() = Eigen::Vector3d(5.0, 0.0, 0.0);
  const Pose before = far;
  MapRefinementOutcome out =
      refiner.refine(cornerDepthForMapRefinement(camera), camera, Covariance6d::Identity(), o, &far);
  EXPECT_FALSE(out.applied);
  EXPECT_TRUE(far.isApprox(before));
  const cv::Mat nan(camera.height, camera.width, CV_32FC1, cv::Scalar(std::nanf("")));
  Pose pose = offsetPose();
  out = refiner.refine(nan, camera, Covariance6d::Identity(), o, &pose);
  EXPECT_FALSE(out.applied);
  EXPECT_EQ(out.points, 0);
  EXPECT_TRUE(pose.isApprox(offsetPose()));
  Covariance6d bad = Covariance6d::Identity();
  bad(0, 0) = std::nan("");
  out = refiner.refine(cornerDepthForMapRefinement(camera), camera, bad, o, &pose);
  EXPECT_FALSE(out.applied) << "a prior with NaN: the pose stays";
  EXPECT_THROW(
      refiner.refine(cv::Mat(camera.height, camera.width, CV_16UC1), camera, Covariance6d::Identity(), o, &pose),
      Error);
}

TEST(MapRefinement, BadOptionsAndMapsAreErrors) {
  const auto bad = [](auto change) {
    MapRefinementOptions o;
    change(&o);
    EXPECT_THROW(o.validate(), Error);
  };
  bad([](MapRefinementOptions* o) { o->enabled = 2; });
  bad([](MapRefinementOptions* o) { o->prior_weight = -1.0; });
  bad([](MapRefinementOptions* o) { o->prior_weight = std::nan(""); });
  bad([](MapRefinementOptions* o) { o->pixel_stride = 0; });
  bad([](MapRefinementOptions* o) { o->sigma_m = 0.0; });
  bad([](MapRefinementOptions* o) { o->iterations = 0; });
  EXPECT_NO_THROW(MapRefinementOptions{}.validate());
  EXPECT_THROW(MapRefiner(MapCloud{}), Error);

  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "btrf_map_refinement_test";
  std::filesystem::create_directories(dir);
  const std::string model = (dir / "scene.btrf").string();
  std::filesystem::remove(mapPathFor(model));
  EXPECT_EQ(openMapRefiner(model), nullptr) << "no map beside the model: no refinement";
  std::ofstream(mapPathFor(model)) << "not a PCD file";
  try {
    openMapRefiner(model);
    ADD_FAILURE() << "a corrupt map file must be an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("scene.map.pcd"), std::string::npos) << e.what();
  }
  saveMapCloud(mapPathFor(model), cornerMapForMapRefinement());
  const auto refiner = openMapRefiner(model);
  ASSERT_NE(refiner, nullptr);
  EXPECT_GT(refiner->size(), 1000u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace btrf
