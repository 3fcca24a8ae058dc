// LiveLearner (learning/live_learner.h, the node's ~learn) without ROS: keyframes by motion, frames made only for
// keyframes, the keyframe cap, the swap period, flush and reset; background retraining without a structure (trained
// from the first keyframes, validated, committed, then retrained as the keyframes grow), and the complete model it
// hands out (calibration fitted on held-out keyframes, keypoint map, map), saved and opened as a model file.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <filesystem>
#include <thread>

#include "btrf/forest/trainer.h"
#include "btrf/geometry/pose.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/synthetic/synthetic.h"
#include "btrf/learning/live_learner.h"
#include "btrf/pipeline/model.h"
#include "btrf/pipeline/model_loader.h"

namespace {

const btrf::SyntheticScene& scene() {
  static const btrf::SyntheticScene s([] {
    btrf::SyntheticSceneOptions o;
    o.width = 160;
    o.height = 120;
    o.focal_px = 146.25;
    o.frames = 20;
    o.block = 10;
    return o;
  }());
  return s;
}

const btrf::Forest& structure() {
  static const btrf::Forest forest = [] {
    std::vector<btrf::RgbdFrame> frames;
    for (int i = 0; i < 10; ++i) frames.push_back(scene().render(i));
    btrf::TrainingOptions t;
    t.num_trees = 2;
    t.pixels_per_frame = 300;
    t.threads = 1;  // also run under TSan (scripts/run_hardening.sh tsan-ci): no OpenMP team needed here
    return btrf::trainForest(frames, t);
  }();
  return forest;
}

// Waits up to `seconds` for the learner's trainings to reach `retrains`; whether they did.
bool waitForRetrains(const btrf::LiveLearner& learner, int64_t retrains, int seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  while (learner.status().retrains < retrains && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(seconds))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  return learner.status().retrains >= retrains;
}

}  // namespace

TEST(LiveLearner, KeyframesByMotionCapSwapPeriodFlushAndReset) {
  btrf::LiveLearningOptions o;
  o.retrain = false;  // refilling only
  o.keyframes.distance_m = 0.05;  // keyframes by motion (the defaults, 0 and 0, take every frame)
  o.keyframes.angle_deg = 5.0;
  o.max_keyframes = 3;
  o.swap_period_s = 1000.0;  // only the first keyframe (none swapped before) and flush() hand out a forest
  o.adaptation.pixels_per_frame = 200;
  btrf::LiveLearner learner(&structure(), o, {}, {});
  EXPECT_EQ(learner.reset()->forest->numTrees(), 2u);
  EXPECT_EQ(learner.status().adapter.leaves_filled, 0);
  int made = 0;
  const auto add = [&](int i, const Eigen::Matrix4d& pose, bool* keyframe) {
    return learner.addFrame([&] { ++made; return scene().render(i); }, pose, keyframe);
  };
  bool keyframe = false;
  Eigen::Matrix4d pose = scene().pose(0);
  EXPECT_TRUE(add(0, pose, &keyframe)) << "the first keyframe goes to the model at once";
  EXPECT_TRUE(keyframe);
  EXPECT_FALSE(add(0, pose, &keyframe)) << "no motion: no keyframe, nothing to swap";
  EXPECT_FALSE(keyframe);
  EXPECT_EQ(made, 1) << "a frame that is no keyframe is never made";
  Eigen::Matrix4d moved = pose;
  moved(0, 3) += 0.06;  // beyond learn_keyframe_distance (0.05 m)
  EXPECT_FALSE(add(1, moved, &keyframe)) << "within the swap period";
  EXPECT_TRUE(keyframe);
  EXPECT_TRUE(learner.flush()) << "flush hands out what changed";
  EXPECT_FALSE(learner.flush()) << "nothing changed since";
  moved(0, 3) += 0.06;
  add(2, moved, &keyframe);
  EXPECT_TRUE(keyframe);
  moved(0, 3) += 0.06;
  add(3, moved, &keyframe);
  EXPECT_FALSE(keyframe) << "learn_max_keyframes 3 reached";
  btrf::LiveLearner::Status s = learner.status();
  EXPECT_EQ(s.keyframes, 3);
  EXPECT_TRUE(s.capped);
  EXPECT_EQ(s.swaps, 2);
  EXPECT_GT(s.adapter.leaves_filled, 0);
  EXPECT_GE(s.last_swap_age_s, 0.0);
  EXPECT_LE(s.adapter.samples, s.adapter.leaves_total * o.adaptation.reservoir_size);
  learner.reset();
  s = learner.status();
  EXPECT_EQ(s.keyframes, 0);
  EXPECT_EQ(s.adapter.leaves_filled, 0);
  EXPECT_FALSE(s.capped);
  EXPECT_TRUE(add(4, moved, &keyframe)) << "after a reset the first keyframe is swapped in at once";
  EXPECT_TRUE(keyframe);
  // A frame that cannot be learnt throws and leaves the next frame a keyframe.
  EXPECT_THROW(learner.addFrame([] { return btrf::RgbdFrame(); }, pose, &keyframe), std::exception);
  add(5, pose, &keyframe);
  EXPECT_TRUE(keyframe);
}

TEST(LiveLearner, SwapPeriodZeroHandsOutEveryKeyframe) {
  btrf::LiveLearningOptions o;
  o.retrain = false;
  o.swap_period_s = 0.0;
  o.adaptation.pixels_per_frame = 100;
  o.keyframes.distance_m = 0.0;
  o.keyframes.angle_deg = 0.0;  // every frame
  btrf::LiveLearner learner(&structure(), o, {}, {});
  for (int i = 0; i < 3; ++i) {
    bool keyframe = false;
    EXPECT_TRUE(learner.addFrame([i] { return scene().render(i); }, scene().pose(i), &keyframe)) << i;
    EXPECT_TRUE(keyframe);
  }
  EXPECT_EQ(learner.status().swaps, 3);
}

TEST(LiveLearner, WithoutAStructureNeedsRetraining) {
  btrf::LiveLearningOptions o;
  o.retrain = false;
  EXPECT_THROW(btrf::LiveLearner(nullptr, o, {}, {}), std::exception);
  o.retrain = true;
  EXPECT_THROW(btrf::LiveLearner(nullptr, o, {}, {}), std::exception) << "retraining needs an installer";
}

TEST(LiveLearner, RetrainsFromTheKeyframesWithoutAStructureAndCommitsTheForest) {
  btrf::LiveLearningOptions o;
  o.keyframes.distance_m = 0.0;
  o.keyframes.angle_deg = 0.0;  // every frame
  o.retrain_min_keyframes = 4;
  o.retrain_growth = 2.0;
  o.retrain_validation = 4;
  o.swap_period_s = 1000.0;  // the refilled forest only from flush()
  o.map_voxel_m = 0.0;       // no map thread: every install below is a retraining's
  btrf::RgbdRelocalizerOptions r;
  r.threads = 1;
  std::mutex m;
  std::vector<std::pair<std::string, std::shared_ptr<const btrf::Model>>> installed;
  btrf::LiveLearner learner(nullptr, o, r, [&](btrf::LiveLearner& l, const auto& retrained) {
    std::lock_guard<std::mutex> lock(m);
    if (std::shared_ptr<const btrf::Model> f = l.commit(retrained)) installed.emplace_back(retrained.message, f);
  });
  EXPECT_EQ(learner.reset(), nullptr) << "no structure: nothing to relocalize with yet";
  EXPECT_THROW(learner.snapshot(), std::exception);
  EXPECT_FALSE(learner.status().has_structure);
  const auto wait_for = [&](int64_t retrains) { return waitForRetrains(learner, retrains, 120); };
  bool keyframe = false;
  for (int i = 0; i < 3; ++i) EXPECT_FALSE(learner.addFrame([i] { return scene().render(i); }, scene().pose(i), &keyframe));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(learner.status().retrains, 0) << "fewer than learn_retrain_min_keyframes";
  EXPECT_FALSE(learner.addFrame([] { return scene().render(3); }, scene().pose(3), &keyframe));
  ASSERT_TRUE(wait_for(1)) << "no training within 120 s";
  btrf::LiveLearner::Status s = learner.status();
  {
    std::lock_guard<std::mutex> lock(m);
    ASSERT_EQ(installed.size(), 1u) << s.last_retrain;
    EXPECT_NE(installed[0].first.find("trained on 4 of 4 keyframes"), std::string::npos) << installed[0].first;
  }
  EXPECT_TRUE(s.retrained_in_use);
  EXPECT_TRUE(s.has_structure);
  EXPECT_EQ(s.retrains_adopted, 1);
  EXPECT_EQ(s.stored_keyframes, 4);
  EXPECT_EQ(s.stored_bytes, 4 * 160 * 120 * (3 + 4));
  EXPECT_EQ(learner.snapshot().forest->numTrees(), 5u) << "the structure in use is the retrained one";
  // It relocalizes a kept keyframe.
  const btrf::RgbdRelocalizer relocalizer(installed[0].second->forest, r);
  const btrf::RelocalizationResult result = relocalizer.relocalize(scene().render(1));
  ASSERT_TRUE(result.success) << result.failure_reason;
  EXPECT_LT(btrf::poseError(result.world_from_camera.matrix(), scene().pose(1)).translation_m, 0.05);
  EXPECT_FALSE(learner.flush()) << "no keyframe since the retrained forest: it stays";
  // The retrained structure is refilled from the kept keyframes: a new keyframe makes that forest current.
  EXPECT_EQ(s.adapter.frames, 4);
  EXPECT_GT(s.adapter.leaves_filled, 0);
  // Growth 2: the next training waits for 8 keyframes.
  for (int i = 4; i < 7; ++i) EXPECT_FALSE(learner.addFrame([i] { return scene().render(i); }, scene().pose(i), &keyframe));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(learner.status().retrains, 1);
  s = learner.status();
  EXPECT_TRUE(s.retrained_in_use);
  EXPECT_EQ(s.adapter.frames, 7);
  const std::shared_ptr<const btrf::Model> refilled = learner.flush();
  ASSERT_TRUE(refilled) << "the refilled forest with the three new keyframes";
  EXPECT_EQ(refilled->forest->numTrees(), 5u);
  for (int i : {1, 2}) {  // keyframes refilled at the rebase (a 4-frame structure: new views are not its strength)
    const btrf::RelocalizationResult rr = btrf::RgbdRelocalizer(refilled->forest, r).relocalize(scene().render(i));
    ASSERT_TRUE(rr.success) << i << ": " << rr.failure_reason;
    EXPECT_LT(btrf::poseError(rr.world_from_camera.matrix(), scene().pose(i)).translation_m, 0.05) << i;
  }
  learner.addFrame([] { return scene().render(7); }, scene().pose(7), &keyframe);
  ASSERT_TRUE(wait_for(2));
  // 8 / 3 = 2 newest keyframes to hold out: too few to compare, the structure in use stays.
  EXPECT_NE(learner.status().last_retrain.find("trained on 8 of 8 keyframes"), std::string::npos)
      << learner.status().last_retrain;
  EXPECT_NE(learner.status().last_retrain.find("kept the structure in use"), std::string::npos)
      << learner.status().last_retrain;
  // A reset forgets the keyframes and empties the leaves; the retrained structure stays.
  ASSERT_TRUE(learner.reset());
  s = learner.status();
  EXPECT_EQ(s.adapter.leaves_filled, 0);
  EXPECT_TRUE(s.retrained_in_use) << "the retrained structure stays";
  EXPECT_EQ(s.stored_keyframes, 0);
  EXPECT_EQ(s.keyframes, 0);
}

TEST(LiveLearner, StopEndsTheTrainingThreadAndNoTrainingStartsAfter) {
  btrf::LiveLearningOptions o;
  o.keyframes.distance_m = 0.0;
  o.keyframes.angle_deg = 0.0;
  btrf::RgbdRelocalizerOptions r;
  r.threads = 1;
  std::atomic<int> installs{0};
  btrf::LiveLearner learner(nullptr, o, r, [&](btrf::LiveLearner& l, const auto& retrained) {
    if (l.commit(retrained)) ++installs;
  });
  bool keyframe = false;
  for (int i = 0; i < 3; ++i) learner.addFrame([i] { return scene().render(i); }, scene().pose(i), &keyframe);
  learner.stop();  // the first training may be running: it is abandoned or finishes its install, then the thread ends
  const int64_t retrains = learner.status().retrains;
  const int after_stop = installs;
  for (int i = 3; i < 12; ++i) learner.addFrame([i] { return scene().render(i); }, scene().pose(i), &keyframe);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(learner.status().retrains, retrains) << "no training after stop()";
  EXPECT_EQ(installs, after_stop);
  EXPECT_EQ(learner.status().keyframes, 12) << "keyframes are still taken";
  learner.stop();  // idempotent
}

// The model a retraining hands out is complete: a calibration fitted on the pooled held-out keyframes, the kept
// keyframes' keypoint map and map (so that the verifier and ~map_cloud have them); saved with saveModel it opens as a
// model file and relocalizes as it did live.
TEST(LiveLearner, RetrainedModelIsCompleteAndReopensFromItsFilesWithTheSameResults) {
  btrf::LiveLearningOptions o;
  o.retrain_min_keyframes = 4;
  o.retrain_validation = 10;
  o.swap_period_s = 1000.0;
  o.map_voxel_m = 0.02;
  o.map_growth = 1.5;
  o.keypoint_map = true;  // off by default (its cost at 30 Hz): on here, so that the saved model has one
  btrf::RgbdRelocalizerOptions r;
  r.threads = 1;
  std::mutex m;
  std::shared_ptr<const btrf::Model> last;
  btrf::LiveLearner learner(nullptr, o, r, [&](btrf::LiveLearner& l, const auto& retrained) {
    std::lock_guard<std::mutex> lock(m);
    if (std::shared_ptr<const btrf::Model> f = l.commit(retrained)) last = f;
  });
  const auto wait_for = [&](int64_t retrains) { return waitForRetrains(learner, retrains, 180); };
  bool keyframe = false;
  // The scene's frames over and over (each a keyframe), five at a time, each time until no training runs: the
  // retrainings come as the keyframes grow by 1.5x, and each holds out the newest (at most 10) and pools their poses.
  int fed = 0;
  while (!learner.status().calibrated && fed < 200) {
    for (int k = 0; k < 5; ++k, ++fed)
      learner.addFrame(
          [i = fed % 20] {
            btrf::RgbdFrame f = scene().render(i);
            f.has_pose = false;  // as a frame converted from messages: the pose is the learner's argument
            return f;
          },
          scene().pose(fed % 20), &keyframe);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto t0 = std::chrono::steady_clock::now();
    while (learner.status().retraining && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(wait_for(1));
  const btrf::LiveLearner::Status s = learner.status();
  EXPECT_GE(s.calibration_samples, 5) << s.last_retrain;
  EXPECT_TRUE(s.calibrated) << s.last_retrain;
  EXPECT_GT(s.keypoints, 0u) << s.last_retrain;
  EXPECT_GT(s.map_points, 100u) << s.last_retrain;
  // The map thread's last map has every keyframe once learning stops (flush), whatever the growth since.
  learner.flush();
  const auto t0 = std::chrono::steady_clock::now();
  while (learner.status().mapped_keyframes < fed && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(learner.status().mapped_keyframes, fed);
  EXPECT_GE(learner.status().map_builds, 3) << "built as the keyframes grew";
  EXPECT_NE(s.last_retrain.find("calibration fitted on"), std::string::npos) << s.last_retrain;
  {
    std::lock_guard<std::mutex> lock(m);
    ASSERT_TRUE(last);
    EXPECT_TRUE(last->map) << "the model handed out has the map";
    EXPECT_TRUE(last->forest->keypointMap()) << "and the keypoint map";
    EXPECT_GT(last->forest->poseCalibration().fitted_poses, 0) << "and the fitted calibration";
  }
  const btrf::Model live = learner.snapshot();
  ASSERT_TRUE(live.map);
  ASSERT_TRUE(live.refiner) << "a map to verify and refine against";
  const std::string dir = ::testing::TempDir() + "btrf_live_model";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/live.btrf";
  btrf::saveModel(live, path, false);
  EXPECT_TRUE(std::filesystem::exists(btrf::mapPathFor(path)));
  EXPECT_THROW(btrf::saveModel(live, path, false), std::exception) << "an existing model is never replaced silently";
  const btrf::Model reopened = btrf::loadModel(path);
  EXPECT_EQ(reopened.forest->poseCalibration().fitted_poses, live.forest->poseCalibration().fitted_poses);
  ASSERT_TRUE(reopened.forest->keypointMap());
  EXPECT_EQ(reopened.forest->keypointMap()->size(), live.forest->keypointMap()->size());
  EXPECT_EQ(reopened.map->size(), live.map->size());
  btrf::PipelineOptions p;
  p.rgbd.threads = 1;
  const auto a = btrf::openRelocalizer(live, p), b = btrf::openRelocalizer(path, p);
  int placed = 0;
  std::string refused;
  // Half of 8 frames at least: the live model is whatever the retrainings that finished gave (timing: one run in
  // about a dozen under a loaded ctest placed 2 of 4 frames); the same poses from its files, always.
  for (int i : {1, 2, 5, 7, 10, 13, 16, 18}) {
    const btrf::RgbdFrame f = scene().render(i);
    const btrf::RelocalizationResult ra = a->relocalize(f), rb = b->relocalize(f);
    ASSERT_EQ(ra.success, rb.success) << i << ": " << ra.failure_reason << " / " << rb.failure_reason;
    if (!ra.success) {
      refused += " frame " + std::to_string(i) + ": " + ra.failure_reason + ";";
      continue;
    }
    ++placed;
    EXPECT_LT((ra.world_from_camera.matrix() - rb.world_from_camera.matrix()).norm(), 1e-6) << i;
    EXPECT_LT(btrf::poseError(ra.world_from_camera.matrix(), scene().pose(i)).translation_m, 0.05) << i;
  }
  EXPECT_GE(placed, 4) << "the live model (" << live.describe() << "; last retraining: " << s.last_retrain
                        << ") refused" << refused;
  std::filesystem::remove_all(dir);
}
