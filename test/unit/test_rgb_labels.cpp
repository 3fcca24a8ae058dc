// The RGB-only model's label geometry: multi-view refinement of depth labels (label_triangulation.h) and the
// point map with its guided matching stage (point_map.h), on the synthetic scene where the true scene
// coordinate of every keypoint is known.
#include <algorithm>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "btrf/error.h"
#include "btrf/geometry/pixel_grid.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/pipeline/rgb_relocalizer.h"
#include "btrf/rgb/label_triangulation.h"
#include "btrf/rgb/point_map.h"
#include "btrf/rgb/rgb_model_file.h"
#include "btrf/synthetic/synthetic.h"
#include "rgb_scene.h"

using namespace btrf;

namespace {

struct Scene {
  std::vector<RgbdFrame> train, test;
  CameraModel camera;
};

const Scene& scene() {
  static const Scene s = [] {
    const SyntheticScene scene(btrf::test::rgbSceneOptions());
    Scene out;
    out.camera = scene.camera();
    for (int i = 0; i < scene.frameCount(); ++i)
      (scene.isTraining(i) ? out.train : out.test).push_back(scene.render(i));
    return out;
  }();
  return s;
}

double medianOf(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Per frame: the samples from depth scaled by `depth_scale` (a misregistered depth camera puts labels off
// along the ray), and the true labels of the same keypoints.
void samplesOf(double depth_scale, std::vector<RgbSampleSet>* biased, std::vector<RgbSampleSet>* truth,
               std::vector<Eigen::Matrix4d>* poses) {
  const RgbTrainingOptions o;
  for (const RgbdFrame& f : scene().train) {
    const cv::Mat scaled = f.depth * depth_scale;
    biased->push_back(rgbSamplesFromRgbd(f.color, scaled, f.camera, f.camera, f.world_from_camera, o));
    truth->push_back(rgbSamplesFromRgbd(f.color, f.depth, f.camera, f.camera, f.world_from_camera, o));
    poses->push_back(f.world_from_camera);
  }
}

}  // namespace

TEST(LabelTriangulation, PullsBiasedDepthLabelsOntoTheTruePoints) {
  std::vector<RgbSampleSet> biased, truth;
  std::vector<Eigen::Matrix4d> poses;
  samplesOf(1.02, &biased, &truth, &poses);
  std::vector<RgbSampleSet> labels = biased;
  // The scene lies 2-6 m away: the rays of nearby frames fix the depth only to about 10 cm, so the default prior
  // (2 % of the depth) would hold the labels near the biased depth; a loose prior lets the rays decide.
  LabelTriangulationOptions o;
  o.depth_sigma_fraction = 0.5;
  const LabelTriangulationStats stats = triangulateLabels(&labels, poses, scene().camera, o);
  std::vector<double> before, after;  // over the refined labels
  for (size_t k = 0; k < labels.size(); ++k) {
    ASSERT_EQ(labels[k].world.size(), truth[k].world.size());
    for (size_t s = 0; s < truth[k].world.size(); ++s) {
      if (labels[k].world[s] == biased[k].world[s]) continue;
      before.push_back((biased[k].world[s] - truth[k].world[s]).norm());
      after.push_back((labels[k].world[s] - truth[k].world[s]).norm());
    }
  }
  ASSERT_FALSE(before.empty());
  std::printf("triangulated %lld of %lld labels (%.2f rays each); their median error %.2f cm -> %.2f cm\n",
              static_cast<long long>(stats.refined), static_cast<long long>(stats.samples),
              static_cast<double>(stats.observations) / std::max<int64_t>(1, stats.refined), 100 * medianOf(before),
              100 * medianOf(after));
  EXPECT_EQ(stats.refined, static_cast<int64_t>(before.size()));
  EXPECT_GT(static_cast<double>(stats.refined) / stats.samples, 0.3);
  EXPECT_GE(stats.observations, 2 * stats.refined);
  EXPECT_LT(medianOf(after), 0.75 * medianOf(before));  // measured 8.1 -> 5.0 cm

  // Off: the labels stay as they are.
  std::vector<RgbSampleSet> again, unused;
  std::vector<Eigen::Matrix4d> poses2;
  samplesOf(1.05, &again, &unused, &poses2);
  const std::vector<Eigen::Vector3f> untouched = again.front().world;
  o.neighbours = 0;
  EXPECT_EQ(triangulateLabels(&again, poses2, scene().camera, o).refined, 0);
  EXPECT_EQ(again.front().world, untouched);
  // Mismatched sizes and bad options are errors.
  poses2.pop_back();
  o.neighbours = 6;
  EXPECT_THROW(triangulateLabels(&again, poses2, scene().camera, o), Error);
  o.ratio = 0.f;
  EXPECT_THROW(o.validate(), Error);
}

TEST(PointMap, TrainedWithTheForestKeptByTheFileAndRefinesThePose) {
  RgbTrainingOptions o;
  o.num_trees = 2;
  o.descriptor_dims = 32;
  o.point_map = true;
  RgbSampleSet samples;
  for (const RgbdFrame& f : scene().train)
    samples.append(rgbSamplesFromRgbd(f.color, f.depth, f.camera, f.camera, f.world_from_camera, o));
  auto forest = std::make_shared<RgbForest>(trainRgbForest(samples, scene().camera, o));
  const RgbPointMap& map = forest->pointMap();
  ASSERT_EQ(map.size(), samples.world.size());
  EXPECT_EQ(map.dims, 32);
  EXPECT_EQ(map.descriptors.size(), map.size() * 32);
  const RgbForest back = deserializeRgbForest(serializeRgbForest(*forest));
  EXPECT_EQ(back.pointMap().positions, map.positions);
  EXPECT_EQ(back.pointMap().descriptors, map.descriptors);

  // The guided stage at the true pose matches keypoints to the map points they see.
  const RgbdFrame& f = scene().test.front();
  const SiftKeypoints kp = detectRootSift(f.color, o.sift);
  const std::vector<float> d = forest->projection().projectAll(kp.root_sift);
  const Pose truth(f.world_from_camera.inverse());
  GuidedMatchingOptions g;
  g.min_matches = 12;  // 56 keypoints in this 320 x 240 frame
  const GuidedMatches m = guidedMatches(map, kp.pixels, d, f.camera, truth, g, g.radius_px);
  std::printf("guided matches at the true pose: %zu of %zu keypoints\n", m.world.size(), kp.pixels.size());
  ASSERT_GT(m.world.size(), 30u);
  int close = 0;
  for (size_t i = 0; i < m.world.size(); ++i) {
    const Eigen::Vector3d p = truth * m.world[i];
    const Eigen::Vector2d u(f.camera.fx * p.x() / p.z() + f.camera.cx, f.camera.fy * p.y() / p.z() + f.camera.cy);
    close += (u - m.pixels[i]).norm() < 2.0;
  }
  EXPECT_GT(close, static_cast<int>(0.8 * m.world.size()));
  // From a pose 3 cm off, the stage comes back to within 1 cm.
  Pose off = truth;
  off.translation() += Eigen::Vector3d(0.03, -0.02, 0.01);
  GuidedMatches inliers;
  ASSERT_TRUE(guidedRefine(map, kp.pixels, d, f.camera, g, 20, &off, &inliers));
  EXPECT_LT((off.inverse().translation() - truth.inverse().translation()).norm(), 0.01);
  EXPECT_GE(static_cast<int>(inliers.world.size()), g.min_matches);
  // Off, or without a map: the pose is left alone.
  Pose same = truth;
  g.radius_px = 0;
  EXPECT_FALSE(guidedRefine(map, kp.pixels, d, f.camera, g, 20, &same, nullptr));
  EXPECT_FALSE(guidedRefine(RgbPointMap{}, kp.pixels, d, f.camera, GuidedMatchingOptions{}, 20, &same, nullptr));
  EXPECT_TRUE(same.isApprox(truth));

  // End to end with and without the stage: both relocalize the test frames.
  RgbRelocalizerOptions with, without;
  without.guided.radius_px = 0;
  for (const RgbRelocalizerOptions& ro : {with, without}) {
    const RgbRelocalizer relocalizer(forest, ro);
    std::vector<FrameEvaluation> evals;
    for (const RgbdFrame& t : scene().test) {
      RgbdFrame colour_only = t;
      colour_only.depth = cv::Mat();
      evals.push_back(evaluateFrame(t, relocalizer.relocalize(colour_only)));
    }
    const EvaluationSummary s = summarize(evals);
    std::printf("guided radius %.0f px: %.1f %% within 5 cm / 5 deg, median %.2f cm\n", ro.guided.radius_px,
                s.pct_5cm_5deg, s.median_translation_cm);
    EXPECT_GE(s.pct_5cm_5deg, 70.0);
  }
}

// The grid that both searches use (label refinement, guided matching) finds exactly the points a brute-force
// pass finds, with points on the border, outside the image and in the same cell.
TEST(PixelGrid, FindsExactlyThePointsWithinTheRadius) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-5.f, 325.f), v(-5.f, 245.f);
  std::vector<Eigen::Vector2f> points;
  for (int i = 0; i < 2000; ++i) points.emplace_back(u(rng), v(rng));
  points.emplace_back(0.f, 0.f);
  points.emplace_back(319.99f, 239.99f);
  points.emplace_back(100.f, 100.f);
  points.emplace_back(100.f, 100.f);  // a duplicate: both found
  const btrf::PixelGrid grid(points, 320, 240, 12.0);
  ASSERT_EQ(grid.size(), points.size());
  for (const Eigen::Vector2d q : {Eigen::Vector2d(100, 100), Eigen::Vector2d(0, 0), Eigen::Vector2d(319, 239),
                                  Eigen::Vector2d(-3, 120), Eigen::Vector2d(160.5, 7.25)}) {
    for (double radius : {0.0, 5.0, 12.0, 30.0}) {
      std::vector<int> found, expected;
      grid.forEachWithin(q.x(), q.y(), radius, [&](int i) { found.push_back(i); });
      for (size_t i = 0; i < points.size(); ++i)
        if ((points[i].cast<double>() - q).squaredNorm() <= radius * radius) expected.push_back(static_cast<int>(i));
      std::sort(found.begin(), found.end());
      EXPECT_EQ(found, expected) << "query " << q.transpose() << ", radius " << radius;
    }
  }
}
