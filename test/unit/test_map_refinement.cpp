// The refinement against the scene's map (map/map_refinement.h): a corner of three planes seen by a camera, the
// pose started a few centimetres off.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include <Eigen/Geometry>
#include <pcl/io/pcd_io.h>

#include "btrf/error.h"
#include "btrf/forest/trainer.h"
#include "btrf/map/map_refinement.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/synthetic/synthetic.h"
#include "rgb_scene.h"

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
  EXPECT_LT(out.residual_rms_m, 0.003) << "exact depth against a 2 cm grid of the same planes";
  // The right half of the view 5 m away, beyond the map: about half the points match, fewer than min_points; the
  // pose stays, and the matched points and their residual are reported.
  cv::Mat half = depth.clone();
  half.colRange(half.cols / 2, half.cols).setTo(5.0f);
  o.min_points = static_cast<int>(0.75 * out.points);
  Pose stays = offsetPose();
  const MapRefinementOutcome few = refiner.refine(half, camera, Covariance6d::Identity() * 1e-4, o, &stays, 1);
  EXPECT_FALSE(few.applied);
  EXPECT_GT(few.points, 100);
  EXPECT_LT(few.points, o.min_points);
  EXPECT_GT(few.residual_rms_m, 0.003) << "the residual at the start, 2.2 cm off";
  EXPECT_TRUE(stays.isApprox(offsetPose()));
}

TEST(MapRefinement, AViewTheMapDoesNotExplainIsNotRefined) {
  // The back wall seen as a checkerboard of tiles 3 cm before and behind the map's (something the map never saw,
  // that no rigid motion fits): its points lie about 3 cm from the map's surfaces, above max_residual_m (1.2 cm),
  // and the pose stays; with the check off it moves.
  const MapRefiner refiner(cornerMapForMapRefinement());
  const CameraModel camera = cornerCamera();
  cv::Mat depth = cornerDepthForMapRefinement(camera);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u)
      if (depth.at<float>(v, u) > 1.999f) depth.at<float>(v, u) = ((u / 8 + v / 8) % 2 == 0) ? 1.97f : 2.03f;
  MapRefinementOptions o;
  o.prior_weight = 1e-3;
  Pose pose = offsetPose();
  MapRefinementOutcome out = refiner.refine(depth, camera, Covariance6d::Identity() * 1e-4, o, &pose, 1);
  EXPECT_FALSE(out.applied);
  EXPECT_GT(out.residual_rms_m, o.max_residual_m);
  EXPECT_TRUE(pose.isApprox(offsetPose()));
  o.max_residual_m = 0.0;
  out = refiner.refine(depth, camera, Covariance6d::Identity() * 1e-4, o, &pose, 1);
  EXPECT_TRUE(out.applied) << "max_residual_m 0: no such check";
}

// The verifier's evidence: at the true pose the map explains nearly every point of the corner and its rendering
// agrees with the depth; 10 cm or 10 degrees off, much less; the right half of the view replaced by a wall 5 m away
// (unseen by the map) halves the share and leaves the rendered cells consistent where the map is.
TEST(MapRefinement, AgreementSaysHowMuchOfTheFrameTheMapExplains) {
  const MapRefiner refiner(cornerMapForMapRefinement());
  const CameraModel camera = cornerCamera();
  const cv::Mat depth = cornerDepthForMapRefinement(camera);
  PoseVerifierOptions o;
  o.pixel_stride = 2;
  o.render_stride = 4;
  const MapAgreement at_truth = refiner.agreement(depth, camera, Pose::Identity(), o, 1);
  EXPECT_GT(at_truth.valid, 3000);
  EXPECT_GT(at_truth.share(), 0.95);
  EXPECT_GT(at_truth.visibility(), 0.9);
  EXPECT_LT(at_truth.seenThrough(), 0.1) << "cells on the corner's edges";
  Pose shifted = Pose::Identity();
  shifted.translation() = Eigen::Vector3d(0.1, -0.1, 0.1);
  Pose turned = Pose::Identity();
  turned.linear() = Eigen::AngleAxisd(10.0 * M_PI / 180.0, Eigen::Vector3d(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
  for (const Pose& off : {shifted, turned}) {
    const MapAgreement a = refiner.agreement(depth, camera, off, o, 1);
    EXPECT_EQ(a.valid, at_truth.valid) << "the frame's points do not depend on the pose";
    EXPECT_LT(a.share(), 0.6 * at_truth.share());
  }
  PoseVerifierOptions normals = o;  // exact depth: the normals from depth neighbours agree with the map's
  normals.min_normal_cos = 0.9;
  const MapAgreement with_normals = refiner.agreement(depth, camera, Pose::Identity(), normals, 1);
  EXPECT_GT(with_normals.share(), 0.9);
  EXPECT_LT(with_normals.valid, at_truth.valid) << "points without neighbours for a normal (edges) are left out";
  EXPECT_GT(at_truth.fineShare(), 0.9) << "exact depth: within fine_m too";
  EXPECT_LE(at_truth.fineShare(), at_truth.share());
  cv::Mat half = depth.clone();
  half.colRange(half.cols / 2, half.cols).setTo(5.0f);
  const MapAgreement a = refiner.agreement(half, camera, Pose::Identity(), o, 2);
  EXPECT_NEAR(a.share(), 0.5 * at_truth.share(), 0.08);
  EXPECT_GT(a.seenThrough(), 0.3) << "the wall 5 m away lies behind the map's surfaces";
  const cv::Mat nan(camera.height, camera.width, CV_32FC1, cv::Scalar(std::nanf("")));
  EXPECT_EQ(refiner.agreement(nan, camera, Pose::Identity(), o).valid, 0);
  EXPECT_EQ(refiner.agreement(nan, camera, Pose::Identity(), o).share(), 0.0);
  EXPECT_THROW(refiner.agreement(cv::Mat(camera.height, camera.width, CV_16UC1), camera, Pose::Identity(), o), Error);
  PoseVerifierOptions bad = o;
  bad.min_share = 1.5;
  EXPECT_THROW(refiner.agreement(depth, camera, Pose::Identity(), bad), Error);
}

// Only the back wall: the geometry pins z and the two rotations off its normal, and lets the pose slide in x and
// y. Without a prior (weight 0) nothing holds the slide but the correspondences: with the pose's inlier pairs in
// the objective the refinement lands on the truth; without them it stays wherever the start put it in x, y.
TEST(MapRefinement, CorrespondencesHoldThePoseWhereThePlanesLetItSlide) {
  MapCloud wall;
  for (double x = -1.5; x <= 1.5; x += 0.02)
    for (double y = -1.2; y <= 1.2; y += 0.02) {
      pcl::PointXYZRGB p;
      p.x = static_cast<float>(x);
      p.y = static_cast<float>(y);
      p.z = 2.0f;
      wall.push_back(p);
    }
  const MapRefiner refiner(wall);
  const CameraModel camera = cornerCamera();
  const cv::Mat depth(camera.height, camera.width, CV_32FC1, cv::Scalar(2.0f));
  PointPairs pairs;  // exact correspondences at the truth (identity)
  for (int v = 5; v < camera.height; v += 10)
    for (int u = 5; u < camera.width; u += 10) {
      const Eigen::Vector3f c = camera.unproject(u, v, 2.0).cast<float>();
      pairs.camera.push_back(c);
      pairs.world.push_back(c);
    }
  MapRefinementOptions o;
  o.prior_weight = 0.0;
  o.iterations = 20;
  Pose start = Pose::Identity();
  start.translation() = Eigen::Vector3d(0.04, -0.03, 0.02);
  Pose with = start, without = start;
  EXPECT_TRUE(refiner.refine(depth, camera, Covariance6d::Identity(), o, &with, 1, &pairs).applied);
  EXPECT_LT(with.translation().norm(), 0.002) << with.translation().transpose();
  o.correspondence_sigma_m = 0.0;  // the geometry alone
  refiner.refine(depth, camera, Covariance6d::Identity(), o, &without, 1, &pairs);
  EXPECT_LT(std::abs(without.translation().z()), 0.002) << "the wall pins z";
  EXPECT_GT(std::hypot(without.translation().x(), without.translation().y()), 0.03) << "and not x, y";
  o.correspondence_sigma_m = -1.0;
  EXPECT_THROW(o.validate(), Error);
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
  bad([](MapRefinementOptions* o) { o->max_residual_m = -0.01; });
  bad([](MapRefinementOptions* o) { o->covariance_scale = 0.0; });
  bad([](MapRefinementOptions* o) { o->covariance_scale = std::nan(""); });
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

// The map file stores the normals (computing them took 4.7 s of a demo model's 4.9 s load): read back, they give
// the refiner the same points and the same refined pose as normals computed at loading; an old map file (x y z rgb
// only) still loads, its normals computed.
TEST(MapRefinement, StoredNormalsGiveTheSameRefinementAsComputedOnes) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("btrf_map_normals_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const MapCloud corner = cornerMapForMapRefinement();
  const std::string path = (dir / "corner.map.pcd").string();
  saveMapCloud(path, corner);
  MapNormals stored;
  const MapCloud back = loadMapCloud(path, &stored);
  ASSERT_EQ(back.size(), corner.size());
  ASSERT_EQ(stored.size(), corner.size());
  const MapNormals computed = computeMapNormals(corner);
  int finite = 0;
  for (size_t i = 0; i < corner.size(); ++i) {
    const Eigen::Vector3f a = stored[i].getNormalVector3fMap(), b = computed[i].getNormalVector3fMap();
    if (!a.allFinite()) {
      EXPECT_FALSE(b.allFinite()) << i;
      continue;
    }
    ++finite;
    EXPECT_EQ(a, b) << i;  // the same floats, as written
  }
  EXPECT_GT(finite, static_cast<int>(corner.size()) * 9 / 10);
  const MapRefiner from_file(back, stored), from_points(corner);
  EXPECT_EQ(from_file.size(), from_points.size());
  Pose a = offsetPose(), b = offsetPose();
  const Covariance6d prior = 1e-4 * Covariance6d::Identity();
  const MapRefinementOutcome ra =
      from_file.refine(cornerDepthForMapRefinement(cornerCamera()), cornerCamera(), prior, MapRefinementOptions{}, &a, 1);
  const MapRefinementOutcome rb = from_points.refine(cornerDepthForMapRefinement(cornerCamera()), cornerCamera(), prior,
                                                     MapRefinementOptions{}, &b, 1);
  EXPECT_TRUE(ra.applied);
  EXPECT_EQ(ra.points, rb.points);
  EXPECT_TRUE(a.isApprox(b, 1e-12)) << a.matrix() << "\n" << b.matrix();
  // A map file without normals (written before 2026-12-25): no normals read, the refiner computes them.
  const std::string old_path = (dir / "old.map.pcd").string();
  ASSERT_EQ(pcl::io::savePCDFileBinary(old_path, corner), 0);
  MapNormals none;
  const MapCloud old = loadMapCloud(old_path, &none);
  EXPECT_TRUE(none.empty());
  EXPECT_EQ(MapRefiner(old, none).size(), from_points.size());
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
    // The end-to-end test's scene and forest (about 55 % within 5 cm / 5 deg).
    const SyntheticScene synthetic(test::endToEndSceneOptions());
    for (int i = 0; i < synthetic.frameCount(); ++i)
      (synthetic.isTraining(i) ? out.train : out.test).push_back(synthetic.render(i));
    out.forest = std::make_shared<const Forest>(trainForest(out.train, test::endToEndTrainingOptions()));
    MapCloudBuilder builder;
    for (const RgbdFrame& f : out.train) builder.add(f, f.world_from_camera);
    out.map = std::make_shared<const MapRefiner>(builder.cloud());
    return out;
  }();
  return s;
}

// The refinement without the verifier (verifier 0): every accepted pose refined, kept as it comes.
TEST(MapRefinement, ThePipelineRefinesEveryAcceptedPoseAndKeepsTheMapAcrossOptions) {
  const MapRefinementScene& s = mapRefinementScene();
  RgbdRelocalizerOptions on, off;
  EXPECT_EQ(on.map_refinement.enabled, 1) << "the default";
  on.verifier.enabled = off.verifier.enabled = 0;
  // The test frames are this scene's unseen blocks: the map (of the training frames) explains none of them within
  // max_residual_m (the RMS distances are 14-17 mm, against about 2 mm in trained views; below), so by default none
  // is refined. Without that check the refinement runs on every accepted pose.
  on.map_refinement.max_residual_m = 0.0;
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
    EXPECT_EQ(b.map_residual_mm, -1.0);
    EXPECT_FALSE(b.map_refined);
    EXPECT_TRUE(b.world_from_camera.isApprox(c.world_from_camera)) << "map_refinement 0 is a model without a map";
    EXPECT_EQ(a.success, b.success) << "the refinement moves poses; it does not accept or reject them";
    if (a.success) {
      EXPECT_GE(a.map_points, 0);
      if (a.map_points > 0)  // unseen views: the map does not explain them (why the defaults refine none, below)
        EXPECT_GT(a.map_residual_mm, 1000.0 * RgbdRelocalizerOptions{}.map_refinement.max_residual_m);
      if (a.map_refined) {  // the covariance of a refined pose is the forest's, scaled (runMapRefinement)
        const RelocalizationResult forest_only = without_map.relocalize(f);
        EXPECT_TRUE(a.covariance.isApprox(on.map_refinement.covariance_scale * forest_only.covariance));
      } else if (a.map_points > 0) {
        EXPECT_TRUE(a.covariance.isApprox(b.covariance)) << "not refined: the forest's covariance as it is";
      }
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

  // The defaults: a view the map explains (training frames) is refined; a pose is refined exactly when its matched
  // points' RMS distance is within max_residual_m.
  RgbdRelocalizerOptions defaults;
  defaults.verifier.enabled = 0;
  const RgbdRelocalizer by_default(s.forest, defaults, nullptr, nullptr, s.map);
  int trained_refined = 0, trained = 0;
  for (size_t i = 0; i < s.train.size(); i += 6, ++trained) {
    const RelocalizationResult a = by_default.relocalize(s.train[i]);
    ASSERT_TRUE(a.success) << "training frame " << i << ": " << a.failure_reason;
    EXPECT_LT(a.map_residual_mm, 5.0) << "training frame " << i;
    trained_refined += a.map_refined;
  }
  EXPECT_EQ(trained_refined, trained) << "every trained view is refined";
  int checked = 0;
  for (size_t i = 0; i < s.test.size(); i += 4) {
    const RelocalizationResult a = by_default.relocalize(s.test[i]);
    if (!a.success) continue;
    ++checked;
    EXPECT_GT(a.map_points, 0) << "test frame " << i;
    EXPECT_FALSE(a.map_refined) << "test frame " << i << ": " << a.map_residual_mm << " mm";
    EXPECT_TRUE(a.covariance.isApprox(without_map.relocalize(s.test[i]).covariance)) << "not refined, not scaled";
  }
  EXPECT_GT(checked, 5);
}

// The verifier (the default with a map): each frame's candidates are weighed by the map's agreement; the pose given
// is the candidate the map explains best, a refined pose only where it explains more than its unrefined one, and
// no pose where the best explains less than verifier_min_share or a disagreeing candidate nearly as much.
TEST(MapRefinement, TheVerifierGivesTheCandidateTheMapExplainsBestOrNone) {
  const MapRefinementScene& s = mapRefinementScene();
  const RgbdRelocalizerOptions defaults;
  EXPECT_EQ(defaults.verifier.enabled, 1) << "the default";
  const RgbdRelocalizer verified(s.forest, defaults, nullptr, nullptr, s.map);
  RgbdRelocalizerOptions never = defaults;
  never.verifier.min_share = 1.0;
  const RgbdRelocalizer refusing(s.forest, never, nullptr, nullptr, s.map);
  RgbdRelocalizerOptions off = defaults;
  off.verifier.enabled = 0;
  off.map_refinement.enabled = 0;
  const RgbdRelocalizer forest_only(s.forest, off, nullptr, nullptr, s.map);
  int given = 0, refined = 0, refused_low = 0, forest_poses = 0;
  std::vector<RgbdFrame> frames = s.test;
  for (size_t i = 0; i < s.train.size(); i += 5) frames.push_back(s.train[i]);
  for (const RgbdFrame& f : frames) {
    const RelocalizationResult r = verified.relocalize(f), plain = forest_only.relocalize(f);
    EXPECT_EQ(plain.map_share, -1.0) << "no verifier: no share";
    EXPECT_TRUE(plain.candidates.empty());
    forest_poses += plain.success;
    if (!plain.success) {
      EXPECT_FALSE(r.success && r.candidates.empty());
      continue;
    }
    ASSERT_FALSE(r.candidates.empty()) << "the forest's pose is a candidate";
    EXPECT_EQ(r.candidates[0].source, "forest");
    EXPECT_TRUE(r.candidates[0].world_from_camera.isApprox(plain.world_from_camera));
    EXPECT_GE(r.timings.verify_ms, 0.0);
    const PoseCandidate* chosen = nullptr;
    double best = -1.0;
    for (const PoseCandidate& c : r.candidates) {
      EXPECT_GE(c.map_share, 0.0);
      EXPECT_LE(c.map_share, 1.0);
      if (c.chosen) {
        EXPECT_EQ(chosen, nullptr) << "one candidate is given";
        chosen = &c;
      }
      best = std::max(best, c.map_share);
    }
    if (r.success) {
      ++given;
      ASSERT_NE(chosen, nullptr);
      EXPECT_TRUE(chosen->world_from_camera.isApprox(r.world_from_camera));
      EXPECT_DOUBLE_EQ(chosen->map_share, r.map_share);
      EXPECT_GE(r.map_share, defaults.verifier.min_share);
      if (r.map_refined) {
        ++refined;
        EXPECT_GE(chosen->fine_share, r.candidates[0].fine_share + defaults.verifier.refine_margin)
            << "a refined pose explains at least as much within fine_m as the forest's";
        EXPECT_EQ(chosen->source, "forest refined");
      }
    } else {
      EXPECT_EQ(chosen, nullptr);
      EXPECT_NE(r.failure_reason.find("the verifier"), std::string::npos) << r.failure_reason;
      refused_low += r.map_share < defaults.verifier.min_share;
    }
    const RelocalizationResult none = refusing.relocalize(f);
    EXPECT_FALSE(none.success) << "verifier_min_share 1: no pose is explained enough";
    EXPECT_NE(none.failure_reason.find("verifier_min_share"), std::string::npos) << none.failure_reason;
  }
  std::printf("verifier on the synthetic scene: %d of %d forest poses given (%d refined), %d refused below the share\n",
              given, forest_poses, refined, refused_low);
  EXPECT_GT(given, forest_poses / 2);
  EXPECT_GT(refined, 0);
}

}  // namespace
}  // namespace btrf
