// End to end: train on the synthetic scene and on a subset of the real 7-Scenes redkitchen frames,
// relocalize held-out frames, and check the accuracy against floors that a broken pipeline cannot reach.
#include <filesystem>
#include <memory>

#include <gtest/gtest.h>

#include "btrf/dataset/dataset.h"
#include "btrf/forest/trainer.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/synthetic/synthetic.h"
#include "rgb_scene.h"
#include "shared_data.h"

using namespace btrf;

namespace {

struct Outcome {
  EvaluationSummary backtracking;  // N_max = 16
  EvaluationSummary descent;       // N_max = 1
  std::shared_ptr<const Forest> forest;
};

Outcome trainAndEvaluate(const std::vector<RgbdFrame>& train, const std::vector<RgbdFrame>& test,
                         const TrainingOptions& training) {
  auto forest = std::make_shared<const Forest>(trainForest(train, training));
  Outcome out;
  out.forest = forest;
  for (int n_max : {16, 1}) {
    RgbdRelocalizerOptions o;
    o.prediction.max_leaves = n_max;
    const RgbdRelocalizer relocalizer(forest, o);
    std::vector<FrameEvaluation> evals;
    for (const RgbdFrame& f : test) evals.push_back(evaluateFrame(f, relocalizer.relocalize(f)));
    (n_max == 16 ? out.backtracking : out.descent) = summarize(evals);
  }
  return out;
}

void report(const char* what, const EvaluationSummary& s) {
  std::printf(
      "%s: %.1f %% within 5 cm / 5 deg, %.1f %% within 10 cm / 10 deg, median %.2f cm %.2f deg, %d without pose, %.1f "
      "ms/frame\n",
      what, s.pct_5cm_5deg, s.pct_10cm_10deg, s.median_translation_cm, s.median_rotation_deg, s.frames_without_pose,
      s.median_timings.total_ms);
}

using btrf::test::sharedData;

}  // namespace

TEST(EndToEnd, SyntheticSceneIsRelocalized) {
  const SyntheticScene scene(btrf::test::endToEndSceneOptions());
  std::vector<RgbdFrame> train, test;
  for (int i = 0; i < scene.frameCount(); ++i) (scene.isTraining(i) ? train : test).push_back(scene.render(i));
  const TrainingOptions t = btrf::test::endToEndTrainingOptions();
  const Outcome o = trainAndEvaluate(train, test, t);
  report("synthetic, N_max=16", o.backtracking);
  report("synthetic, N_max=1", o.descent);
  // Measured 55.0 % (N_max = 16; 61.7 % within 10 cm / 10 deg; 56.7 % before the leaf descriptors were quantized to
  // 8 bits) and 55.0 % (N_max = 1), median 4.1 cm: the
  // scene's plain wall, door and ceiling and its repeated tiles and posters are hard on purpose. A forest that
  // learnt nothing scores 0.
  EXPECT_GE(o.backtracking.pct_5cm_5deg, 45.0);
  EXPECT_GE(o.backtracking.pct_10cm_10deg, 55.0);
  EXPECT_LT(o.backtracking.median_translation_cm, 5.0);

  // Tighter refinement stages (refine_thresholds_m) move the pose only: a pose accepted without them is accepted
  // with them, its inliers still counted within inlier_threshold_m (they were once counted within the last
  // stage's threshold, and min_inlier_ratio rejected three quarters of redkitchen's far-view poses).
  RgbdRelocalizerOptions plain, staged;
  plain.refine_thresholds_m.clear();
  staged.refine_thresholds_m = {0.05, 0.03};
  staged.refine_below_inlier_ratio = 1.0;  // every frame (the default runs them below a ratio of 0.3 only)
  const RgbdRelocalizer without_stages(o.forest, plain), with_stages(o.forest, staged);
  int accepted = 0, still_accepted = 0;
  long inliers_without = 0, inliers_with = 0;
  for (size_t i = 0; i < test.size(); ++i) {
    const RgbdFrame& f = test[i];
    const RelocalizationResult a = without_stages.relocalize(f);
    if (!a.success) continue;
    ++accepted;
    const RelocalizationResult b = with_stages.relocalize(f);
    still_accepted += b.success ? 1 : 0;
    // The pose moves, so a frame may lose some inliers; counted within the last stage's 3 cm it lost most.
    EXPECT_GE(b.inliers, a.inliers * 3 / 4) << "test frame " << i;
    EXPECT_GE(b.inlier_ratio, a.inlier_ratio * 0.75) << "test frame " << i;
    inliers_without += a.inliers;
    inliers_with += b.success ? b.inliers : 0;
  }
  EXPECT_GE(inliers_with, inliers_without * 9 / 10);
  EXPECT_GE(accepted, static_cast<int>(test.size()) / 2);
  EXPECT_GE(still_accepted, accepted * 9 / 10);  // a pose near min_inlier_ratio may move just below it
}

TEST(EndToEnd, RedkitchenSubsetBeatsTheFloor) {
  const std::string dir = sharedData("7scenes-redkitchen");
  ASSERT_TRUE(std::filesystem::is_directory(dir));
  DatasetOptions train_opts, test_opts;
  train_opts.split_file = dir + "/train.txt";
  test_opts.split_file = dir + "/test.txt";
  const Dataset train_set = openDataset(dir, train_opts);
  const Dataset test_set = openDataset(dir, test_opts);
  ASSERT_EQ(train_set.frames.size(), 250u);
  ASSERT_EQ(test_set.frames.size(), 250u);
  std::vector<RgbdFrame> train, test;
  for (size_t i = 0; i < train_set.frames.size(); i += 4) train.push_back(train_set.load(i));  // 63 frames
  for (size_t i = 3; i < test_set.frames.size(); i += 8) test.push_back(test_set.load(i));     // 31 frames
  TrainingOptions t;
  t.num_trees = 3;
  t.pixels_per_frame = 2000;
  const Outcome o = trainAndEvaluate(train, test, t);
  report("redkitchen subset, N_max=16", o.backtracking);
  report("redkitchen subset, N_max=1", o.descent);
  // Measured 90.3 % (N_max = 16; 93.5 % with float leaf descriptors: one frame) and 90.3 % (N_max = 1), median
  // 1.8 cm, on 63 training and 31 test frames.
  EXPECT_GE(o.backtracking.pct_5cm_5deg, 80.0);
  EXPECT_LT(o.backtracking.median_translation_cm, 3.0);
}
