// The RGB-D model's keypoint map (forest/keypoint_map.h, rgb/keypoint_matching.h) and the keypoint stage of the
// RGB-D pipeline: built from keyframes, matched by a query frame's keypoints, a pose from the matches alone, and
// the forest's outcome kept when the stage has none.
#include <memory>

#include <gtest/gtest.h>

#include "btrf/error.h"
#include "btrf/forest/trainer.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/rgb/keypoint_matching.h"
#include "btrf/synthetic/synthetic.h"
#include "rgb_scene.h"

using namespace btrf;

namespace {

struct KeypointScene {
  std::vector<RgbdFrame> train, test;
  std::shared_ptr<const Forest> forest;  // a small forest with the training frames' keypoint map
};

const KeypointScene& keypointScene() {
  static const KeypointScene s = [] {
    KeypointScene out;
    const SyntheticScene synthetic(test::rgbSceneOptions());
    for (int i = 0; i < synthetic.frameCount(); ++i)
      (synthetic.isTraining(i) ? out.train : out.test).push_back(synthetic.render(i));
    TrainingOptions t;
    t.num_trees = 2;
    t.pixels_per_frame = 300;
    t.max_offset_pm = 65.f;
    t.wht.patch_size_pm = 32.f;
    Forest forest = trainForest(out.train, t);
    KeypointMapOptions k;
    k.keyframes.distance_m = 0.0;  // every training frame
    k.keyframes.angle_deg = 0.0;
    forest.setKeypointMap(std::make_shared<const KeypointMap>(buildKeypointMap(out.train, k)));
    out.forest = std::make_shared<const Forest>(std::move(forest));
    return out;
  }();
  return s;
}

}  // namespace

TEST(KeypointMap, BuiltFromKeyframesOnly) {
  const KeypointScene& s = keypointScene();
  ASSERT_TRUE(s.forest->hasKeypointMap());
  const KeypointMap& all = *s.forest->keypointMap();
  EXPECT_GT(all.size(), 10u * s.train.size()) << "keypoints with depth in every training frame";
  EXPECT_EQ(all.descriptors.size(), all.size() * kKeypointDescriptorSize);
  // The same frame five times: one keyframe by the default rule (the camera did not move).
  const std::vector<RgbdFrame> still(5, s.train[3]);
  const KeypointMap one = buildKeypointMap(still, KeypointMapOptions{});
  KeypointMapOptions every;
  every.keyframes.distance_m = every.keyframes.angle_deg = 0.0;
  const KeypointMap five = buildKeypointMap(still, every);
  EXPECT_GT(one.size(), 0u);
  EXPECT_EQ(five.size(), 5 * one.size());
  // Frames without pose or depth add nothing.
  std::vector<RgbdFrame> bare(2, s.train[3]);
  bare[0].has_pose = false;
  bare[1].depth = cv::Mat();
  EXPECT_TRUE(buildKeypointMap(bare, every).empty());
}

TEST(KeypointMap, MatchesATrainingFrameToItsOwnPoints) {
  const KeypointScene& s = keypointScene();
  const KeypointMatcher matcher(s.forest->keypointMap());
  const RgbdFrame& f = s.train[5];
  const SiftKeypoints kp = detectRootSift(f.color, SiftOptions{});
  const std::vector<KeypointMatch> matches = matcher.match(kp.root_sift, 0.8f, 0.05);
  ASSERT_GT(matches.size(), 10u);
  int own = 0, with_depth = 0;
  for (const KeypointMatch& m : matches) {
    Eigen::Vector3d p;
    if (!keypointCameraPoint(kp.pixels[m.keypoint], f.depth, f.camera, f.camera, 0.05, &p)) continue;
    ++with_depth;
    const Eigen::Vector3f world =
        (f.world_from_camera.topLeftCorner<3, 3>() * p + f.world_from_camera.topRightCorner<3, 1>()).cast<float>();
    own += (world - matcher.map().positions[m.point]).norm() < 0.02f;
  }
  ASSERT_GT(with_depth, 10);
  EXPECT_GE(own, with_depth * 9 / 10) << own << " of " << with_depth << " matched to their own point";
  // A ratio of 0.01 lets no match through; bad descriptors are an error, none at all no match.
  EXPECT_TRUE(matcher.match(kp.root_sift, 0.01f, 0.05).empty());
  EXPECT_THROW(matcher.match(cv::Mat(3, 64, CV_32F, cv::Scalar(0.1)), 0.8f, 0.05), Error);
  EXPECT_TRUE(matcher.match(cv::Mat(), 0.8f, 0.05).empty());
  EXPECT_THROW(KeypointMatcher(std::make_shared<const KeypointMap>()), Error);
}

TEST(KeypointMap, StageGivesPosesFromTheMatchesAndKeepsTheForestsOutcomeWithoutOne) {
  const KeypointScene& s = keypointScene();
  RgbdRelocalizerOptions always, never, defaults;
  always.keypoints.below_inlier_ratio = 1.01;  // after every forest outcome
  always.keypoints.min_inliers = 15;           // the 320 x 240 frames have few keypoints
  never.keypoints.enabled = 0;
  const RgbdRelocalizer with_stage(s.forest, always), without_stage(s.forest, never), by_default(s.forest, defaults);
  EXPECT_NE(with_stage.describe().find("keypoint map"), std::string::npos) << with_stage.describe();
  std::vector<FrameEvaluation> keypoint_poses;
  for (const RgbdFrame& f : s.test) {
    const RelocalizationResult a = with_stage.relocalize(f);
    EXPECT_GE(a.keypoint_matches, 0);
    if (a.from_keypoints) {
      EXPECT_TRUE(a.success);
      EXPECT_GE(a.inliers, always.keypoints.min_inliers);
      EXPECT_GT(a.timings.keypoint_ms, 0.0);
      keypoint_poses.push_back(evaluateFrame(f, a));
    }
    const RelocalizationResult b = without_stage.relocalize(f);
    EXPECT_EQ(b.keypoint_matches, -1);
    EXPECT_FALSE(b.from_keypoints);
    EXPECT_EQ(b.timings.keypoint_ms, 0.0);
    // By default the stage runs only where the forest gives no pose: a forest pose stands as it was.
    const RelocalizationResult c = by_default.relocalize(f);
    if (b.success) {
      EXPECT_EQ(c.keypoint_matches, -1);
      EXPECT_TRUE(c.world_from_camera.isApprox(b.world_from_camera));
    } else {
      EXPECT_GE(c.keypoint_matches, 0) << "the stage ran after the forest's failure";
    }
  }
  ASSERT_GE(keypoint_poses.size(), s.test.size() / 2) << "the stage gave a pose for most test frames";
  // Measured: 26 keypoint poses of 40 test frames, 76.9 % of them within 5 cm / 5 deg (the 320 x 240 frames have
  // few keypoints; the scene's repeated tiles are hard on purpose). Matches to wrong points would give about 0.
  std::printf("keypoint stage: %zu poses of %zu test frames, %.1f %% of them within 5 cm / 5 deg\n",
              keypoint_poses.size(), s.test.size(), percentWithin(keypoint_poses, 5.0, 5.0));
  EXPECT_GE(percentWithin(keypoint_poses, 5.0, 5.0), 60.0);

  // A frame without texture: no keypoints, so no keypoint pose; the forest's outcome stands and says why.
  RgbdFrame flat = s.test[0];
  flat.color.setTo(cv::Scalar(128, 128, 128));
  const RelocalizationResult r = with_stage.relocalize(flat);
  EXPECT_FALSE(r.from_keypoints);
  EXPECT_EQ(r.keypoint_matches, 0);
  if (!r.success) EXPECT_NE(r.failure_reason.find("keypoint"), std::string::npos) << r.failure_reason;
  // withOptions keeps the map (and its kd-tree).
  PipelineOptions p;
  p.rgbd = always;
  EXPECT_NE(with_stage.withOptions(p)->describe().find("keypoint map"), std::string::npos);
}

TEST(KeypointMap, BadStageOptionsAreErrors) {
  RgbdRelocalizerOptions o;
  o.keypoints.ratio = 0.f;
  EXPECT_THROW(o.validate(), Error);
  o = RgbdRelocalizerOptions{};
  o.keypoints.min_inliers = 2;
  EXPECT_THROW(o.validate(), Error);
  o = RgbdRelocalizerOptions{};
  o.keypoints.inlier_threshold_m = -1.0;
  EXPECT_THROW(o.validate(), Error);
  o = RgbdRelocalizerOptions{};
  o.keypoints.below_inlier_ratio = 2.0;
  EXPECT_THROW(o.validate(), Error);
  o = RgbdRelocalizerOptions{};
  o.keypoints.enabled = 2;
  EXPECT_THROW(o.validate(), Error);
}
