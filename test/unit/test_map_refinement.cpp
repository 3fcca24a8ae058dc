// The refinement against the scene's map (map/map_refinement.h): a corner of three planes seen by a camera, the
// pose started a few centimetres off.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include <Eigen/Geometry>

#include "btrf/error.h"
#include "btrf/forest/trainer.h"
#include "btrf/map/map_refinement.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/synthetic/synthetic.h"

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
  Covariance6d singular = Covariance6d::Identity();
  singular(2, 2) = 0.0;  // no information about z: no prior, the pose stays
  const MapRefiner corner(cornerMapForMapRefinement());
  Pose pose = offsetPose();
  EXPECT_FALSE(
      corner
          .refine(cornerDepthForMapRefinement(cornerCamera()), cornerCamera(), singular, MapRefinementOptions{}, &pose)
          .applied);
  EXPECT_TRUE(pose.isApprox(offsetPose()));

  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("btrf_map_refinement_test_" + std::to_string(::getpid()));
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
  MapCloud sparse;  // readable, but 10 cm apart: no point has the neighbours for a normal
  for (int i = 0; i < 200; ++i) {
    pcl::PointXYZRGB p;
    p.x = 0.1f * static_cast<float>(i % 20);
    p.y = 0.1f * static_cast<float>(i / 20);
    p.z = 2.0f;
    sparse.push_back(p);
  }
  saveMapCloud(mapPathFor(model), sparse);
  EXPECT_EQ(openMapRefiner(model), nullptr) << "a map too coarse for normals: a warning, the model still loads";
  saveMapCloud(mapPathFor(model), cornerMapForMapRefinement());
  const auto refiner = openMapRefiner(model);
  ASSERT_NE(refiner, nullptr);
  EXPECT_GT(refiner->size(), 1000u);
  std::filesystem::remove_all(dir);
}

// The pipeline with a map: a small forest of the synthetic scene and the map of its training frames.
struct MapRefinementScene {
  std::vector<RgbdFrame> train, test;
  std::shared_ptr<const Forest> forest;
  std::shared_ptr<const MapRefiner> map;
};

const MapRefinementScene& mapRefinementScene() {
  static const MapRefinementScene s = [] {
    MapRefinementScene out;
    SyntheticSceneOptions so;  // the end-to-end test's scene and forest (about 55 % within 5 cm / 5 deg)
    so.width = 320;
    so.height = 240;
    so.focal_px = 292.5;
    so.frames = 120;
    so.block = 20;
    const SyntheticScene synthetic(so);
    for (int i = 0; i < synthetic.frameCount(); ++i)
      (synthetic.isTraining(i) ? out.train : out.test).push_back(synthetic.render(i));
    TrainingOptions t;
    t.num_trees = 3;
    t.pixels_per_frame = 2000;
    t.max_offset_pm = 65.f;
    t.wht.patch_size_pm = 32.f;
    out.forest = std::make_shared<const Forest>(trainForest(out.train, t));
    MapCloudBuilder builder;
    for (const RgbdFrame& f : out.train) builder.add(f, f.world_from_camera);
    out.map = std::make_shared<const MapRefiner>(builder.cloud());
    return out;
  }();
  return s;
}

TEST(MapRefinement, ThePipelineRefinesEveryAcceptedPoseAndKeepsTheMapAcrossOptions) {
  const MapRefinementScene& s = mapRefinementScene();
  RgbdRelocalizerOptions on, off;
  on.map_refinement.enabled = 1;  // opt-in
  off.map_refinement.enabled = 0;
  const RgbdRelocalizer refined(s.forest, on, nullptr, nullptr, s.map);
  const RgbdRelocalizer switched_off(s.forest, off, nullptr, nullptr, s.map);
  const RgbdRelocalizer without_map(s.forest, on);
  EXPECT_NE(refined.describe().find("map of"), std::string::npos) << refined.describe();
  std::vector<FrameEvaluation> with, before;
  int moved = 0, lost = 0;
  for (const RgbdFrame& f : s.test) {
    const RelocalizationResult a = refined.relocalize(f), b = switched_off.relocalize(f), c = without_map.relocalize(f);
    EXPECT_EQ(b.map_points, -1);
    EXPECT_EQ(c.map_points, -1);
    EXPECT_FALSE(b.map_refined);
    EXPECT_TRUE(b.world_from_camera.isApprox(c.world_from_camera)) << "map_refinement 0 is a model without a map";
    EXPECT_EQ(a.success, b.success) << "the refinement moves poses; it does not accept or reject them";
    if (a.success) {
      EXPECT_GE(a.map_points, 0);
      moved += a.map_refined;
      EXPECT_GE(a.timings.map_ms, 0.0);
    } else {
      EXPECT_EQ(a.map_points, -1);
    }
    with.push_back(evaluateFrame(f, a));
    before.push_back(evaluateFrame(f, b));
    if (before.back().translation_cm < 5.0 && before.back().rotation_deg < 5.0 &&
        !(with.back().translation_cm < 10.0 && with.back().rotation_deg < 10.0))
      ++lost;
  }
  const EvaluationSummary sa = summarize(with), sb = summarize(before);
  std::printf(
      "map refinement on the synthetic scene: %d poses moved; median %.2f -> %.2f cm, within 5 cm / 5 deg "
      "%.1f -> %.1f %%\n",
      moved, sb.median_translation_cm, sa.median_translation_cm, sb.pct_5cm_5deg, sa.pct_5cm_5deg);
  // Measured: 40 poses moved, 61.7 -> 63.3 % within 5 cm / 5 deg (median 2.40 -> 2.62 cm). On this scene of repeated
  // tiles on a few large planes the median barely moves: the planes let poses slide, the prior holds them.
  EXPECT_GT(moved, static_cast<int>(s.test.size()) / 4);
  EXPECT_GE(sa.pct_5cm_5deg, sb.pct_5cm_5deg);
  EXPECT_EQ(lost, 0) << "a pose within 5 cm / 5 deg moved more than 10 cm / 10 deg away";
  PipelineOptions p;
  p.rgbd = on;
  EXPECT_NE(refined.withOptions(p)->describe().find("map of"), std::string::npos) << "withOptions keeps the map";
}

}  // namespace
}  // namespace btrf
