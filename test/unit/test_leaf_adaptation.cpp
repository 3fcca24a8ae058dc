// Online leaf adaptation (LeafAdapter): refilling a structure, bounded reservoirs, determinism, empty leaves never
// predicted, reset, and the rejection of bad input.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>

#include <gtest/gtest.h>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/forest/leaf_adaptation.h"
#include "btrf/forest/model_file.h"
#include "btrf/forest/trainer.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/synthetic/synthetic.h"
#include "shared_data.h"

using namespace btrf;

namespace {

// The synthetic scene's training frames at 320 x 240 (the settings of EndToEnd.SyntheticSceneIsRelocalized).
const std::vector<RgbdFrame>& syntheticFrames() {
  static const std::vector<RgbdFrame> frames = [] {
    SyntheticSceneOptions so;
    so.width = 320;
    so.height = 240;
    so.focal_px = 292.5;
    so.frames = 40;
    so.block = 20;
    const SyntheticScene scene(so);
    std::vector<RgbdFrame> out;
    for (int i = 0; i < scene.frameCount(); ++i) out.push_back(scene.render(i));
    return out;
  }();
  return frames;
}

TrainingOptions smallTraining() {
  TrainingOptions t;
  t.num_trees = 2;
  t.pixels_per_frame = 500;
  t.max_offset_pm = 65.f;
  t.wht.patch_size_pm = 32.f;
  t.threads = 2;
  return t;
}

const Forest& trainedForest() {
  static const Forest forest = trainForest(syntheticFrames(), smallTraining());
  return forest;
}

Forest refill(const Forest& structure, const LeafAdaptationOptions& o, const std::vector<RgbdFrame>& frames) {
  LeafAdapter adapter(structure, o);
  for (const RgbdFrame& f : frames) adapter.addFrame(f, f.world_from_camera);
  adapter.updateLeaves(0);
  return adapter.forest();
}

using btrf::test::sharedData;

}  // namespace

// The leaves of this small synthetic forest are far from pure (median spread about 1.2 m: the room's texture
// repeats), so other pixels of the same frames cannot give the trained positions. What refilling must give is
// the trained statistic up to sampling noise: with leaf means (leaf_mode_radius_m = 0) and reservoirs that keep
// every sample, the distance between a refilled and a trained mean, divided by
// sqrt(s_a^2 / n_a + s_b^2 / n_b) (spreads and counts of the two), has a median near 0.9 for a chi
// distribution with 3 degrees of freedom / sqrt(3). Samples routed to another leaf give far larger ratios: the
// same statistic against the next leaf's trained mean (a sibling or a close neighbour) is the control.
// Measured: median 1.02 against the leaf's own mean, 2.65 against the next leaf's.
TEST(LeafAdaptation, RefillFromTheTrainingFramesGivesTheTrainedLeafMeansUpToSamplingNoise) {
  TrainingOptions t = smallTraining();
  t.leaf_mode_radius_m = 0.0;
  const Forest trained = trainForest(syntheticFrames(), t);
  LeafAdaptationOptions o;
  o.reservoir_size = 100000;  // every sample kept
  o.pixels_per_frame = 500;
  const Forest adapted = refill(trained, o, syntheticFrames());
  ASSERT_EQ(adapted.numTrees(), trained.numTrees());
  auto medianRatio = [&](size_t shift) {
    std::vector<double> ratios;
    for (size_t k = 0; k < trained.numTrees(); ++k) {
      const std::vector<TreeLeaf>& a = adapted.trees()[k].leaves;
      const std::vector<TreeLeaf>& b = trained.trees()[k].leaves;
      for (size_t l = 0; l < a.size(); ++l) {
        const TreeLeaf& x = a[l];
        const TreeLeaf& y = b[(l + shift) % b.size()];
        if (x.count == 0) continue;
        const double noise = std::sqrt(double(x.spread) * x.spread / x.count + double(y.spread) * y.spread / y.count);
        if (noise < 1e-6) continue;
        ratios.push_back((x.position - y.position).norm() / noise);
      }
    }
    std::sort(ratios.begin(), ratios.end());
    return ratios.empty() ? std::numeric_limits<double>::infinity() : ratios[ratios.size() / 2];
  };
  int64_t leaves = 0, filled = 0;
  for (size_t k = 0; k < trained.numTrees(); ++k) {
    const Tree& a = adapted.trees()[k];
    const Tree& b = trained.trees()[k];
    ASSERT_EQ(a.nodes.size(), b.nodes.size());
    for (size_t n = 0; n < a.nodes.size(); ++n) {  // the split nodes are kept as they are
      EXPECT_EQ(a.nodes[n].child, b.nodes[n].child);
      EXPECT_EQ(a.nodes[n].threshold, b.nodes[n].threshold);
    }
    leaves += static_cast<int64_t>(a.leaves.size());
    for (const TreeLeaf& l : a.leaves) filled += l.count > 0;
  }
  const double own = medianRatio(0), next = medianRatio(1);
  std::printf("refilled %lld of %lld leaves; median ratio to the sampling noise: %.2f (own leaf), %.2f (next leaf)\n",
              static_cast<long long>(filled), static_cast<long long>(leaves), own, next);
  EXPECT_GT(static_cast<double>(filled) / static_cast<double>(leaves), 0.8);
  EXPECT_LT(own, 1.5);
  EXPECT_GT(next, 2.0);  // the control: the statistic does tell leaves apart
}

TEST(LeafAdaptation, ReservoirsStayBounded) {
  LeafAdaptationOptions o;
  o.reservoir_size = 3;
  o.pixels_per_frame = 2000;
  LeafAdapter adapter(trainedForest(), o);
  for (int i = 0; i < 10; ++i) adapter.addFrame(syntheticFrames()[i], syntheticFrames()[i].world_from_camera);
  const LeafAdaptationStats s = adapter.stats();
  EXPECT_EQ(s.frames, 10);
  EXPECT_EQ(s.samples_seen, 10 * 2000 * 2);
  EXPECT_LE(s.samples, 3 * s.leaves_total);
  EXPECT_LT(s.samples, s.samples_seen);  // replaced ones
  EXPECT_LE(s.bytes, s.leaves_total * (3 * LeafAdapter::kBytesPerSample + 128));
  EXPECT_EQ(s.leaves_filled, 0);  // nothing updated yet
  EXPECT_GT(s.leaves_dirty, 0);
}

TEST(LeafAdaptation, UpdateLeavesRecomputesAtMostTheAskedNumber) {
  LeafAdapter adapter(trainedForest(), LeafAdaptationOptions{});
  adapter.addFrame(syntheticFrames()[0], syntheticFrames()[0].world_from_camera);
  const int64_t dirty = adapter.stats().leaves_dirty;
  ASSERT_GT(dirty, 10);
  EXPECT_EQ(adapter.updateLeaves(10), 10);
  EXPECT_EQ(adapter.stats().leaves_dirty, dirty - 10);
  EXPECT_EQ(adapter.stats().leaves_filled, 10);
  EXPECT_EQ(adapter.updateLeaves(0), dirty - 10);
  EXPECT_EQ(adapter.stats().leaves_dirty, 0);
  EXPECT_EQ(adapter.stats().leaves_filled, dirty);
  EXPECT_EQ(adapter.updateLeaves(0), 0);
}

TEST(LeafAdaptation, SameSeedSameForestWhateverTheThreadCount) {
  const std::vector<RgbdFrame> frames(syntheticFrames().begin(), syntheticFrames().begin() + 6);
  LeafAdaptationOptions o;
  o.reservoir_size = 8;
  o.threads = 1;
  const std::vector<uint8_t> one = serializeForest(refill(trainedForest(), o, frames));
  o.threads = 2;
  EXPECT_EQ(serializeForest(refill(trainedForest(), o, frames)), one);
  o.seed = 2;
  EXPECT_NE(serializeForest(refill(trainedForest(), o, frames)), one);
}

TEST(LeafAdaptation, EmptyLeavesAreNeverPredicted) {
  LeafAdapter adapter(trainedForest(), LeafAdaptationOptions{});
  adapter.addFrame(syntheticFrames()[0], syntheticFrames()[0].world_from_camera);  // one frame: most leaves empty
  adapter.updateLeaves(0);
  const Forest forest = adapter.forest();
  EXPECT_TRUE(forest.hasEmptyLeaves());
  EXPECT_FALSE(trainedForest().hasEmptyLeaves());
  const RgbdFrame& query = syntheticFrames()[30];
  std::vector<PixelSample> pixels;
  for (int v = 5; v < query.depth.rows; v += 10)
    for (int u = 5; u < query.depth.cols; u += 10)
      if (std::isfinite(query.depth.at<float>(v, u)) && query.depth.at<float>(v, u) > 0.f)
        pixels.push_back({static_cast<uint16_t>(u), static_cast<uint16_t>(v), query.depth.at<float>(v, u)});
  for (int n_max : {1, 16}) {
    PredictionOptions p;
    p.max_leaves = n_max;
    std::vector<TreePrediction> out;
    forest.predict(query.color, pixels, p, &out);
    int invalid = 0;
    for (size_t k = 0; k < out.size(); ++k) {
      const Tree& tree = forest.trees()[k % forest.numTrees()];
      if (!out[k].valid()) {
        ++invalid;
        EXPECT_TRUE(out[k].point.array().isNaN().all());
      } else {
        EXPECT_GT(tree.leaves[out[k].leaf].count, 0u);
        EXPECT_TRUE(out[k].point.allFinite());
      }
    }
    EXPECT_GT(invalid, 0) << "N_max " << n_max;  // the test means something
  }
  // A forest with no leaf filled gives no pose, with a reason, and no scene point at the origin.
  LeafAdapter empty(trainedForest(), LeafAdaptationOptions{});
  const RgbdRelocalizer relocalizer(std::make_shared<const Forest>(empty.forest()), RgbdRelocalizerOptions{});
  const RelocalizationResult r = relocalizer.relocalize(query);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure_reason.find("leaf with samples"), std::string::npos) << r.failure_reason;
}

TEST(LeafAdaptation, ResetEmptiesEveryLeaf) {
  LeafAdapter adapter(trainedForest(), LeafAdaptationOptions{});
  const std::vector<uint8_t> fresh = serializeForest(adapter.forest());
  adapter.addFrame(syntheticFrames()[0], syntheticFrames()[0].world_from_camera);
  adapter.updateLeaves(0);
  ASSERT_GT(adapter.stats().leaves_filled, 0);
  const std::vector<uint8_t> once = serializeForest(adapter.forest());
  adapter.reset();
  const LeafAdaptationStats s = adapter.stats();
  EXPECT_EQ(s.frames, 0);
  EXPECT_EQ(s.leaves_filled, 0);
  EXPECT_EQ(s.leaves_dirty, 0);
  EXPECT_EQ(s.samples, 0);
  EXPECT_EQ(serializeForest(adapter.forest()), fresh);
  adapter.addFrame(syntheticFrames()[0], syntheticFrames()[0].world_from_camera);  // the same again
  adapter.updateLeaves(0);
  EXPECT_EQ(serializeForest(adapter.forest()), once);
}

TEST(LeafAdaptation, AdaptedForestRoundTripsThroughTheModelFile) {
  LeafAdapter adapter(trainedForest(), LeafAdaptationOptions{});
  adapter.addFrame(syntheticFrames()[0], syntheticFrames()[0].world_from_camera);
  adapter.updateLeaves(0);
  const std::vector<uint8_t> bytes = serializeForest(adapter.forest());
  const Forest back = deserializeForest(bytes, "adapted.btrf");
  EXPECT_TRUE(back.hasEmptyLeaves());
  EXPECT_EQ(serializeForest(back), bytes);
}

TEST(LeafAdaptation, AdaptedForestKeepsTheStructuresPoseCalibration) {
  Forest structure = trainedForest();
  PoseCalibration fitted;
  fitted.effective_inliers = 7.5;
  fitted.floor_translation_m = 0.004;
  fitted.fitted_poses = 40;
  fitted.fitted_inlier_ratio_p5 = 0.31;
  structure.setPoseCalibration(fitted);
  LeafAdapter adapter(structure, LeafAdaptationOptions{});
  adapter.addFrame(syntheticFrames()[0], syntheticFrames()[0].world_from_camera);
  adapter.updateLeaves(0);
  const Forest back = deserializeForest(serializeForest(adapter.forest()), "adapted.btrf");
  EXPECT_EQ(back.poseCalibration().effective_inliers, 7.5);
  EXPECT_EQ(back.poseCalibration().floor_translation_m, 0.004);
  EXPECT_EQ(back.poseCalibration().fitted_poses, 40);
  EXPECT_EQ(back.poseCalibration().fitted_inlier_ratio_p5, 0.31);  // the wrong-pose bar survives adaptation
}

TEST(LeafAdaptation, BadInputThrows) {
  LeafAdaptationOptions bad;
  bad.reservoir_size = 0;
  EXPECT_THROW(LeafAdapter(trainedForest(), bad), Error);
  bad = {};
  bad.pixels_per_frame = -1;
  EXPECT_THROW(LeafAdapter(trainedForest(), bad), Error);
  EXPECT_THROW(LeafAdapter(Forest{}, LeafAdaptationOptions{}), Error);

  LeafAdapter adapter(trainedForest(), LeafAdaptationOptions{});
  RgbdFrame frame = syntheticFrames()[0];
  Eigen::Matrix4d nan_pose = frame.world_from_camera;
  nan_pose(0, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(adapter.addFrame(frame, nan_pose), Error);
  Eigen::Matrix4d scaled = frame.world_from_camera;
  scaled.topLeftCorner<3, 3>() *= 2.0;
  EXPECT_THROW(adapter.addFrame(frame, scaled), Error);
  Eigen::Matrix4d projective = frame.world_from_camera;
  projective(3, 0) = 0.5;
  EXPECT_THROW(adapter.addFrame(frame, projective), Error);
  RgbdFrame no_depth = frame;
  no_depth.depth = cv::Mat();
  EXPECT_THROW(adapter.addFrame(no_depth, frame.world_from_camera), Error);
  RgbdFrame grey = frame;
  grey.color = cv::Mat(frame.color.rows, frame.color.cols, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW(adapter.addFrame(grey, frame.world_from_camera), Error);
  EXPECT_EQ(adapter.stats().samples_seen, 0);  // nothing was added
  // A frame whose depth is invalid everywhere adds nothing, and is no error.
  RgbdFrame holes = frame;
  holes.depth = cv::Mat(frame.depth.rows, frame.depth.cols, CV_32FC1, cv::Scalar(0.f));
  EXPECT_EQ(adapter.addFrame(holes, frame.world_from_camera), 0);
}

// Real data: a structure trained on a quarter of the redkitchen training frames, refilled from the same frames,
// relocalizes held-out frames about as well as the trained forest.
TEST(LeafAdaptation, RedkitchenRefilledStructureRelocalizes) {
  const std::string dir = sharedData("7scenes-redkitchen");
  ASSERT_TRUE(std::filesystem::is_directory(dir));
  DatasetOptions train_opts, test_opts;
  train_opts.split_file = dir + "/train.txt";
  test_opts.split_file = dir + "/test.txt";
  const Dataset train_set = openDataset(dir, train_opts);
  const Dataset test_set = openDataset(dir, test_opts);
  std::vector<RgbdFrame> train, test;
  for (size_t i = 0; i < train_set.frames.size(); i += 4) train.push_back(train_set.load(i));  // 63 frames
  for (size_t i = 3; i < test_set.frames.size(); i += 8) test.push_back(test_set.load(i));     // 31 frames
  TrainingOptions t;
  t.num_trees = 3;
  t.pixels_per_frame = 2000;
  const auto trained = std::make_shared<const Forest>(trainForest(train, t));
  LeafAdaptationOptions o;
  o.pixels_per_frame = 2000;
  const auto adapted = std::make_shared<const Forest>(refill(*trained, o, train));
  EvaluationSummary summary[2];
  for (int k = 0; k < 2; ++k) {
    const RgbdRelocalizer relocalizer(k == 0 ? trained : adapted, RgbdRelocalizerOptions{});
    std::vector<FrameEvaluation> evals;
    for (const RgbdFrame& f : test) evals.push_back(evaluateFrame(f, relocalizer.relocalize(f)));
    summary[k] = summarize(evals);
    std::printf("%s: %.1f %% within 5 cm / 5 deg, median %.2f cm %.2f deg\n", k == 0 ? "trained" : "refilled",
                summary[k].pct_5cm_5deg, summary[k].median_translation_cm, summary[k].median_rotation_deg);
  }
  EXPECT_GE(summary[1].pct_5cm_5deg, 70.0);
  EXPECT_LT(summary[1].median_translation_cm, 3.5);
}
