// LiveLearner (the nodelet's ~learn, src/ros/live_learner.h) without a master: keyframes by motion, frames made
// only for keyframes, the keyframe cap, the swap period, flush and reset.
#include <gtest/gtest.h>

#include "btrf/forest/trainer.h"
#include "btrf/synthetic/synthetic.h"
#include "live_learner.h"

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

}  // namespace

TEST(LiveLearner, KeyframesByMotionCapSwapPeriodFlushAndReset) {
  btrf::ros::NodeOptions o;
  o.learn = true;
  o.learn_max_keyframes = 3;
  o.learn_swap_period = 1000.0;  // only the first keyframe (none swapped before) and flush() hand out a forest
  o.learn_pixels_per_frame = 200;
  btrf::ros::LiveLearner learner(structure(), o);
  EXPECT_EQ(learner.reset()->numTrees(), 2u);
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
  btrf::ros::LiveLearner::Status s = learner.status();
  EXPECT_EQ(s.keyframes, 3);
  EXPECT_TRUE(s.capped);
  EXPECT_EQ(s.swaps, 2);
  EXPECT_GT(s.adapter.leaves_filled, 0);
  EXPECT_GE(s.last_swap_age_s, 0.0);
  EXPECT_LE(s.adapter.samples, s.adapter.leaves_total * o.learn_reservoir_size);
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
  btrf::ros::NodeOptions o;
  o.learn = true;
  o.learn_swap_period = 0.0;
  o.learn_pixels_per_frame = 100;
  o.learn_keyframe_distance = 0.0;
  o.learn_keyframe_angle = 0.0;  // every frame
  btrf::ros::LiveLearner learner(structure(), o);
  for (int i = 0; i < 3; ++i) {
    bool keyframe = false;
    EXPECT_TRUE(learner.addFrame([i] { return scene().render(i); }, scene().pose(i), &keyframe)) << i;
    EXPECT_TRUE(keyframe);
  }
  EXPECT_EQ(learner.status().swaps, 3);
}
