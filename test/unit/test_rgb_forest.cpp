// The RGB-only pipeline: RootSIFT and its PCA projection, the descriptor-split forest (determinism,
// backtracking), the RGB model file, and end-to-end relocalization without depth at test time on the
// synthetic scene and on a subset of the real 7-Scenes redkitchen frames; the SIFT forest beside an RGB-D forest in
// one RANSAC (RgbdWithSift).
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "btrf/dataset/colmap.h"
#include "btrf/dataset/dataset.h"
#include "btrf/forest/model_file.h"
#include "btrf/forest/trainer.h"
#include "btrf/map/map_cloud.h"
#include "btrf/map/map_refinement.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/pipeline/model_loader.h"
#include "btrf/pipeline/rgb_relocalizer.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/rgb/rgb_model_file.h"
#include "btrf/rgb/rgb_sfm.h"
#include "btrf/synthetic/synthetic.h"
#include "btrf/synthetic/synthetic_sfm.h"
#include "rgb_scene.h"
#include "shared_data.h"

using namespace btrf;

namespace {

struct SyntheticFixture {
  std::vector<RgbdFrame> train, test;
  RgbSampleSet samples;
  CameraModel camera;
};

const SyntheticFixture& synthetic() {
  static const SyntheticFixture fixture = [] {
    const SyntheticScene scene(btrf::test::rgbSceneOptions());
    SyntheticFixture f;
    f.camera = scene.camera();
    for (int i = 0; i < scene.frameCount(); ++i) (scene.isTraining(i) ? f.train : f.test).push_back(scene.render(i));
    RgbTrainingOptions o;
    for (const RgbdFrame& frame : f.train)
      f.samples.append(
          rgbSamplesFromRgbd(frame.color, frame.depth, frame.camera, frame.camera, frame.world_from_camera, o));
    return f;
  }();
  return fixture;
}

// A few frames of the same scene for the unit tests (each ctest process builds its own fixture).
const SyntheticFixture& small() {
  static const SyntheticFixture fixture = [] {
    const SyntheticScene scene(btrf::test::rgbSceneOptions());
    SyntheticFixture f;
    f.camera = scene.camera();
    for (int i : {0, 2, 4, 6, 8}) f.train.push_back(scene.render(i));
    f.test.push_back(scene.render(10));
    RgbTrainingOptions o;
    for (const RgbdFrame& frame : f.train)
      f.samples.append(
          rgbSamplesFromRgbd(frame.color, frame.depth, frame.camera, frame.camera, frame.world_from_camera, o));
    return f;
  }();
  return fixture;
}

RgbTrainingOptions smallOptions() {
  RgbTrainingOptions o;
  o.num_trees = 2;
  o.descriptor_dims = 32;
  return o;
}

const RgbForest& syntheticForest() {
  static const RgbForest forest = trainRgbForest(synthetic().samples, synthetic().camera, smallOptions());
  return forest;
}

const RgbForest& smallRgbForest() {
  static const RgbForest forest = trainRgbForest(small().samples, small().camera, smallOptions());
  return forest;
}

using btrf::test::sharedData;

EvaluationSummary evaluateRgb(std::shared_ptr<const RgbForest> forest, const std::vector<RgbdFrame>& test,
                              const RgbRelocalizerOptions& o) {
  const RgbRelocalizer relocalizer(std::move(forest), o);
  std::vector<FrameEvaluation> evals;
  for (const RgbdFrame& f : test) {
    RgbdFrame colour_only = f;
    colour_only.depth = cv::Mat();  // no depth at test time
    evals.push_back(evaluateFrame(f, relocalizer.relocalize(colour_only)));
  }
  return summarize(evals);
}

}  // namespace

TEST(RootSift, DetectsUnitDescriptorsAndRejectsBadImages) {
  const RgbdFrame& f = small().train.front();
  const SiftKeypoints kp = detectRootSift(f.color, {});
  ASSERT_GT(kp.pixels.size(), 50u);
  ASSERT_EQ(kp.root_sift.rows, static_cast<int>(kp.pixels.size()));
  for (int i = 0; i < kp.root_sift.rows; ++i) {
    EXPECT_NEAR(cv::norm(kp.root_sift.row(i)), 1.0, 1e-4);
    double min_v;
    cv::minMaxLoc(kp.root_sift.row(i), &min_v);
    EXPECT_GE(min_v, 0.0);
  }
  SiftOptions few;
  few.max_keypoints = 20;
  EXPECT_LE(detectRootSift(f.color, few).pixels.size(), 25u);  // ties at the cut may add a few
  EXPECT_THROW(detectRootSift(cv::Mat(), {}), Error);
  EXPECT_THROW(detectRootSift(cv::Mat(10, 10, CV_32FC1, cv::Scalar(0)), {}), Error);
  // A flat image has no keypoints, and that is not an error.
  EXPECT_EQ(detectRootSift(cv::Mat(120, 160, CV_8UC3, cv::Scalar(90, 90, 90)), {}).pixels.size(), 0u);
}

TEST(RootSift, PcaProjectionIsOrthonormalAndNormalised) {
  const cv::Mat& d = small().samples.root_sift;
  const DescriptorProjection p = learnPcaProjection(d, 16);
  ASSERT_EQ(p.dims(), 16);
  for (int a = 0; a < 16; ++a)
    for (int b = 0; b < 16; ++b) {
      double dot = 0;
      for (int k = 0; k < kSiftSize; ++k) dot += p.basis()[a * kSiftSize + k] * p.basis()[b * kSiftSize + k];
      EXPECT_NEAR(dot, a == b ? 1.0 : 0.0, 1e-4);
    }
  const std::vector<float> out = p.projectAll(d.rowRange(0, 10));
  ASSERT_EQ(out.size(), 160u);
  for (int i = 0; i < 10; ++i) {
    double n2 = 0;
    for (int k = 0; k < 16; ++k) n2 += out[i * 16 + k] * out[i * 16 + k];
    EXPECT_NEAR(n2, 1.0, 1e-4);
  }
  EXPECT_TRUE(learnPcaProjection(d, 128).isIdentity());
  EXPECT_THROW(learnPcaProjection(d, 0), Error);
  EXPECT_THROW(learnPcaProjection(d.rowRange(0, 1), 8), Error);
}

TEST(RgbForest, TrainingLabelsComeFromValidDepthOnly) {
  const RgbdFrame& f = small().train.front();
  const RgbSampleSet s = rgbSamplesFromRgbd(f.color, f.depth, f.camera, f.camera, f.world_from_camera, {});
  ASSERT_GT(s.world.size(), 30u);
  EXPECT_LE(static_cast<int64_t>(s.world.size()), s.keypoints);
  // Every label reprojects onto a keypoint's pixel: check through the pose that it lies in front of the camera.
  const Eigen::Matrix4d c_from_w = f.world_from_camera.inverse();
  for (const Eigen::Vector3f& w : s.world) EXPECT_GT((c_from_w * w.cast<double>().homogeneous()).z(), 0.0);
  // No valid depth at all: no sample.
  const cv::Mat invalid(f.depth.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  EXPECT_EQ(rgbSamplesFromRgbd(f.color, invalid, f.camera, f.camera, f.world_from_camera, {}).world.size(), 0u);
  EXPECT_THROW(rgbSamplesFromRgbd(f.color, cv::Mat(), f.camera, f.camera, f.world_from_camera, {}), Error);
}

TEST(RgbForest, BacktrackingWithOneLeafIsDescentAndWithAllLeavesIsBruteForce) {
  const RgbForest& forest = smallRgbForest();
  const RgbTree& tree = forest.trees().front();
  const int dims = forest.dims();
  const std::vector<float> q = forest.projection().projectAll(small().samples.root_sift.rowRange(0, 40));
  for (int i = 0; i < 40; ++i) {
    const float* x = q.data() + i * dims;
    int32_t n = 0;
    while (!tree.nodes[n].isLeaf()) n = tree.nodes[n].child + (x[tree.nodes[n].dim] > tree.nodes[n].threshold);
    RgbPrediction one;
    EXPECT_EQ(forest.predictTree(tree, x, 1, &one), 1);
    EXPECT_EQ(one.leaf, tree.nodes[n].leafIndex());
    // Brute force over every leaf.
    float best = std::numeric_limits<float>::infinity();
    int32_t best_leaf = -1;
    for (size_t l = 0; l < tree.leaves.size(); ++l) {
      float s = 0;
      for (int k = 0; k < dims; ++k) {
        const float d = x[k] - tree.descriptors[l * dims + k] / kLeafDescriptorScale;
        s += d * d;
      }
      if (s < best) {
        best = s;
        best_leaf = static_cast<int32_t>(l);
      }
    }
    RgbPrediction all;
    EXPECT_EQ(forest.predictTree(tree, x, static_cast<int>(tree.leaves.size()) + 5, &all),
              static_cast<int>(tree.leaves.size()));
    EXPECT_EQ(all.leaf, best_leaf);
    EXPECT_NEAR(all.distance, std::sqrt(best), 1e-5);
    RgbPrediction some;
    forest.predictTree(tree, x, 16, &some);
    EXPECT_LE(some.distance, one.distance + 1e-6);  // backtracking never loses the greedy leaf
  }
}

TEST(RgbForest, SameSeedSameBytesWhateverTheThreadCountAndAnotherSeedDiffers) {
  RgbTrainingOptions o = smallOptions();
  o.threads = 1;
  const std::vector<uint8_t> a = serializeRgbForest(trainRgbForest(small().samples, small().camera, o));
  o.threads = 2;
  const std::vector<uint8_t> b = serializeRgbForest(trainRgbForest(small().samples, small().camera, o));
  EXPECT_EQ(a, b);
  o.seed = 2;
  EXPECT_NE(a, serializeRgbForest(trainRgbForest(small().samples, small().camera, o)));
  RgbSampleSet none;
  EXPECT_THROW(trainRgbForest(none, small().camera, o), Error);
}

TEST(RgbModelFile, RoundTripKeepsEveryByteAndPrediction) {
  const RgbForest& forest = smallRgbForest();
  const std::vector<uint8_t> bytes = serializeRgbForest(forest);
  const RgbForest back = deserializeRgbForest(bytes);
  EXPECT_EQ(serializeRgbForest(back), bytes);
  const std::string path = testing::TempDir() + "/rgb_round_trip.btrf";
  saveRgbForest(forest, path);
  EXPECT_TRUE(isRgbModelFile(path));
  EXPECT_EQ(serializeRgbForest(loadRgbForest(path)), bytes);
  // The RGB-D loader refuses an RGB model with a clear message, and the other way round.
  try {
    loadForest(path);
    ADD_FAILURE() << "the RGB-D loader accepted an RGB model";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad magic"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
  EXPECT_FALSE(isRgbModelFile(path));
}

TEST(RgbModelFile, RejectsTruncatedCorruptedFutureAndForeignFiles) {
  const std::vector<uint8_t> bytes = serializeRgbForest(smallRgbForest());
  auto expectError = [](const std::vector<uint8_t>& b, const std::string& fragment) {
    try {
      deserializeRgbForest(b, "test.btrf");
      ADD_FAILURE() << "accepted a bad file, expected: " << fragment;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("test.btrf"), std::string::npos) << e.what();
    }
  };
  for (size_t len : {size_t{0}, size_t{7}, size_t{30}, bytes.size() / 2, bytes.size() - 1})
    expectError(std::vector<uint8_t>(bytes.begin(), bytes.begin() + len), len < 32 ? "bad magic" : "truncated");
  std::vector<uint8_t> flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  expectError(flipped, "checksum");
  std::vector<uint8_t> magic = bytes;
  magic[3] = 'X';
  expectError(magic, "bad magic");
  std::vector<uint8_t> future = bytes;
  future[8] = 99;
  expectError(future, "newer");
  // A consistent checksum over a payload with an absurd tree count: rejected before allocating.
  std::vector<uint8_t> padded = bytes;
  padded.insert(padded.end() - 8, 4, 0);
  expectError(padded, "");
}

TEST(RgbRelocalizer, BadFramesAreFailuresWithAReason) {
  auto forest = std::make_shared<const RgbForest>(smallRgbForest());
  const RgbRelocalizer relocalizer(forest, {});
  RgbdFrame empty;
  EXPECT_FALSE(relocalizer.relocalize(empty).success);
  RgbdFrame flat = small().test.front();
  flat.color = flat.color.clone();  // a cv::Mat copy shares the pixels: the fixture's frame stays as rendered
  flat.color.setTo(cv::Scalar(80, 80, 80));
  const RelocalizationResult r = relocalizer.relocalize(flat);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure_reason.find("keypoints"), std::string::npos) << r.failure_reason;
  RgbdFrame wrong_size = small().test.front();
  wrong_size.camera.width = 640;
  EXPECT_FALSE(relocalizer.relocalize(wrong_size).success);
  // Too few keypoints with a prediction within the descriptor distance: the reason names the RGB knob.
  RgbRelocalizerOptions strict;
  strict.prediction.max_descriptor_distance = 1e-6f;  // no keypoint is that near its leaf
  const RelocalizationResult unmatched = RgbRelocalizer(forest, strict).relocalize(small().test.front());
  EXPECT_FALSE(unmatched.success);
  EXPECT_NE(unmatched.failure_reason.find("cannot give rgb_min_inliers"), std::string::npos)
      << unmatched.failure_reason;
  RgbRelocalizerOptions bad;
  bad.pnp.reprojection_threshold_px = -1;
  EXPECT_THROW(RgbRelocalizer(forest, bad), Error);
}

TEST(RgbEndToEnd, SyntheticSceneIsRelocalizedWithoutDepth) {
  auto forest = std::make_shared<const RgbForest>(syntheticForest());
  const EvaluationSummary s = evaluateRgb(forest, synthetic().test, {});
  std::printf("synthetic RGB only: %.1f %% within 5 cm / 5 deg, median %.2f cm %.2f deg, %d without pose, %.1f ms\n",
              s.pct_5cm_5deg, s.median_translation_cm, s.median_rotation_deg, s.frames_without_pose,
              s.median_timings.total_ms);
  // Measured 80.0 %, median 1.78 cm / 0.20 deg (2 trees, 32-d): the scene's plain walls and repeated
  // tiles are hard on purpose. A forest that learnt nothing scores 0.
  EXPECT_GE(s.pct_5cm_5deg, 70.0);
  EXPECT_LT(s.median_translation_cm, 3.0);
  EXPECT_LT(s.median_rotation_deg, 1.0);
}

// The model's cross-validated inlier count raises the RGB acceptance bar to rgb_min_inliers_cv_factor times it:
// the same pose is kept with the bar just below its inlier count, rejected (naming the bar) just above it, and kept
// again with the factor 0.
TEST(RgbRelocalizer, CrossValidatedInlierCountRaisesTheAcceptanceBar) {
  auto forest = std::make_shared<RgbForest>(syntheticForest());
  RgbdFrame frame;
  for (const RgbdFrame& f : synthetic().test) {
    frame = f;
    frame.depth = cv::Mat();
    if (RgbRelocalizer(forest, {}).relocalize(frame).success) break;
  }
  const RelocalizationResult result = RgbRelocalizer(forest, {}).relocalize(frame);
  ASSERT_TRUE(result.success) << result.failure_reason;
  const double factor = RgbRelocalizerOptions{}.min_inliers_cv_factor;
  ASSERT_GT(factor, 0.0);
  PoseCalibration k = forest->poseCalibration();
  k.fitted_inliers_p5 = (result.inliers - 0.5) / factor;  // the bar: ceil(factor x this) = the pose's inliers
  forest->setPoseCalibration(k);
  EXPECT_TRUE(RgbRelocalizer(forest, {}).relocalize(frame).success);
  k.fitted_inliers_p5 = (result.inliers + 0.5) / factor;  // one inlier more than the pose has
  forest->setPoseCalibration(k);
  const RelocalizationResult rejected = RgbRelocalizer(forest, {}).relocalize(frame);
  EXPECT_FALSE(rejected.success);
  EXPECT_NE(rejected.failure_reason.find("rgb_min_inliers_cv_factor"), std::string::npos) << rejected.failure_reason;
  EXPECT_TRUE(rejected.world_from_camera.isApprox(result.world_from_camera)) << "the same pose, rejected";
  RgbRelocalizerOptions off;
  off.min_inliers_cv_factor = 0.0;
  EXPECT_TRUE(RgbRelocalizer(forest, off).relocalize(frame).success);
  off.min_inliers_cv_factor = 1.5;
  EXPECT_THROW(RgbRelocalizer(forest, off), Error);
}

// The COLMAP path end to end: the synthetic scene's training frames exported as a COLMAP text model
// (btrf_make_synthetic --colmap does the same), read back, keypoints associated with projected 3D points
// within 1 px, and the test frames relocalized from colour alone.
TEST(RgbEndToEnd, SyntheticColmapModelTrainsARelocalizer) {
  const SyntheticScene scene(btrf::test::rgbSceneOptions());
  const std::string dir = testing::TempDir() + "/btrf_rgb_colmap_e2e";
  std::filesystem::remove_all(dir);
  writeColmapText(syntheticSfmModel(scene), dir + "/sparse");
  const SfmModel model = readColmapText(dir + "/sparse");
  ASSERT_EQ(model.images.size(), synthetic().train.size());
  for (const RgbdFrame& f : synthetic().train)
    cv::imwrite(dir + "/" + f.name.substr(f.name.find_last_of('/') + 1) + ".color.png", f.color);
  CameraModel camera;
  const RgbSampleSet samples = rgbSamplesFromSfmModel(model, dir, smallOptions(), &camera);
  EXPECT_EQ(camera, synthetic().camera);
  // Nearly every keypoint has its 3D point within 1 px (the points were made at the keypoints).
  EXPECT_GT(samples.world.size(), 0.9 * samples.keypoints);
  auto forest = std::make_shared<const RgbForest>(trainRgbForest(samples, camera, smallOptions()));
  const EvaluationSummary s = evaluateRgb(forest, synthetic().test, {});
  std::printf("synthetic via COLMAP: %.1f %% within 5 cm / 5 deg, median %.2f cm %.2f deg\n", s.pct_5cm_5deg,
              s.median_translation_cm, s.median_rotation_deg);
  EXPECT_GE(s.pct_5cm_5deg, 70.0);
  EXPECT_LT(s.median_translation_cm, 3.0);
  std::filesystem::remove_all(dir);
}

// Real data: 50 training frames of redkitchen (every 5th of train.txt, labels from depth), 25 test frames
// (every 10th of test.txt) relocalized from colour alone. Fails, not skips, without ../shared/data.
TEST(RgbEndToEnd, RedkitchenSubsetWithoutDepthBeatsTheFloor) {
  const std::string dir = sharedData("7scenes-redkitchen");
  if (!std::filesystem::is_directory(dir)) return;  // the failure is recorded by sharedData
  const std::string tmp = testing::TempDir() + "/btrf_rgb_redkitchen";
  std::filesystem::create_directories(tmp);
  {
    std::ofstream train(tmp + "/train.txt"), test(tmp + "/test.txt");
    for (int block = 0; block < 500; block += 100) {
      for (int i = block; i < block + 50; i += 5) train << i << "\n";
      for (int i = block + 50; i < block + 100; i += 10) test << i << "\n";
    }
  }
  DatasetOptions d;
  d.intrinsics.fx = d.intrinsics.fy = 525.0;  // colour camera
  d.intrinsics.cx = 320.0;
  d.intrinsics.cy = 240.0;
  d.split_file = tmp + "/train.txt";
  const Dataset train = openDataset(dir, d);
  // Depth looked up at the keypoint's own pixel (as registered to colour, the usual 7-Scenes assumption): on
  // the full split this measured 91.6 % against 87.6 % with the depth camera's 585 px mapping (README).
  const CameraModel depth_camera = train.camera;
  RgbTrainingOptions o;
  o.num_trees = 3;
  o.sift.image_scale = 0.5;  // a quarter of the SIFT time (the full-resolution figures are in the README)
  RgbSampleSet samples;
  for (const RgbdFrame& f : loadFramesWithPose(train))
    samples.append(rgbSamplesFromRgbd(f.color, f.depth, f.camera, depth_camera, f.world_from_camera, o));
  ASSERT_GT(samples.world.size(), 10000u);
  auto forest = std::make_shared<const RgbForest>(trainRgbForest(samples, train.camera, o));
  d.split_file = tmp + "/test.txt";
  Dataset test = openDataset(dir, d);
  for (FrameRecord& r : test.frames) r.depth_path.clear();  // colour only
  const std::vector<RgbdFrame> frames = loadFramesWithPose(test);
  ASSERT_EQ(frames.size(), 25u);
  for (const RgbdFrame& f : frames) ASSERT_TRUE(f.depth.empty());
  const EvaluationSummary s = evaluateRgb(forest, frames, {});
  std::printf(
      "redkitchen RGB only (50 train, 25 test frames): %.1f %% within 5 cm / 5 deg, %.1f %% within 10 cm / "
      "10 deg, median %.2f cm %.2f deg, %.1f ms/frame\n",
      s.pct_5cm_5deg, s.pct_10cm_10deg, s.median_translation_cm, s.median_rotation_deg, s.median_timings.total_ms);
  // Measured 88 % within 5 cm / 5 deg, 100 % within 10 cm / 10 deg, median 2.0 cm / 0.56 deg (half-size SIFT,
  // 3 trees). With wrong labels (e.g. depth looked up through the depth camera's 585 px mapping: 84 %) or
  // without learning it drops; a forest that learnt nothing scores 0.
  EXPECT_GE(s.pct_5cm_5deg, 60.0);
  EXPECT_GE(s.pct_10cm_10deg, 85.0);
  EXPECT_LT(s.median_translation_cm, 5.0);
  std::filesystem::remove_all(tmp);
}

namespace {

// An RGB-D forest of the synthetic scene's training frames (as EndToEnd.SyntheticSceneIsRelocalized's, smaller).
std::shared_ptr<const Forest> syntheticRgbdForest() {
  static const std::shared_ptr<const Forest> forest = [] {
    TrainingOptions t;
    t.num_trees = 2;
    t.pixels_per_frame = 1000;
    t.max_offset_pm = 65.f;
    t.wht.patch_size_pm = 32.f;
    return std::make_shared<const Forest>(trainForest(synthetic().train, t));
  }();
  return forest;
}

EvaluationSummary evaluateRgbd(const RgbdRelocalizer& relocalizer, const std::vector<RgbdFrame>& test,
                               double* mean_correspondences) {
  std::vector<FrameEvaluation> evals;
  double sum = 0.0;
  for (const RgbdFrame& f : test) {
    const RelocalizationResult r = relocalizer.relocalize(f);
    sum += r.correspondences;
    evals.push_back(evaluateFrame(f, r));
  }
  *mean_correspondences = sum / test.size();
  return summarize(evals);
}

}  // namespace

// Both forests in one RANSAC: the SIFT forest's keypoints, with the query depth, join the RGB-D forest's pixels as
// 3D-3D correspondences. With 30 forest pixels alone (min_inliers 30: every one would have to be an inlier) the
// RGB-D forest places few frames; with the SIFT forest beside them the pose comes from the keypoints.
TEST(RgbdWithSift, KeypointsJoinTheForestCorrespondencesInOneRansac) {
  auto sift = std::make_shared<const RgbForest>(syntheticForest());
  RgbdRelocalizerOptions few;
  few.num_pixels = 30;
  double alone_n = 0.0, joined_n = 0.0;
  const EvaluationSummary alone = evaluateRgbd(RgbdRelocalizer(syntheticRgbdForest(), few), synthetic().test, &alone_n);
  const RgbdRelocalizer joined(syntheticRgbdForest(), few, sift);
  const EvaluationSummary both = evaluateRgbd(joined, synthetic().test, &joined_n);
  std::printf(
      "synthetic, 30 forest pixels: %.1f %% within 5 cm / 5 deg alone (%.0f correspondences), %.1f %% with the "
      "SIFT forest (%.0f), median %.2f cm %.2f deg\n",
      alone.pct_5cm_5deg, alone_n, both.pct_5cm_5deg, joined_n, both.median_translation_cm, both.median_rotation_deg);
  EXPECT_LE(alone_n, 30.0);
  EXPECT_GT(joined_n, 60.0) << "the keypoints with depth and a prediction join the 30 pixels";
  // Measured 0.0 % alone, 50.0 % joined (median 5.09 cm / 0.63 deg; 76 keypoints a frame beside the 30 pixels).
  EXPECT_GE(both.pct_5cm_5deg, alone.pct_5cm_5deg + 20.0);
  EXPECT_GE(both.pct_5cm_5deg, 35.0);
  EXPECT_NE(joined.describe().find("SIFT forest"), std::string::npos) << joined.describe();
  // withOptions keeps the SIFT forest.
  PipelineOptions o;
  o.rgbd = few;
  const auto again = joined.withOptions(o);
  EXPECT_NE(again->describe().find("SIFT forest"), std::string::npos);
  // sift_weight 2: every keypoint correspondence twice, the forest pixels once.
  o.rgbd.sift_weight = 2;
  double weighted_n = 0.0;
  const std::shared_ptr<const Relocalizer> weighted = joined.withOptions(o);
  const auto& weighted_rgbd = static_cast<const RgbdRelocalizer&>(*weighted);
  evaluateRgbd(weighted_rgbd, synthetic().test, &weighted_n);
  EXPECT_NEAR(weighted_n - alone_n, 2.0 * (joined_n - alone_n), 1e-6);
  o.rgbd.sift_weight = 0;
  EXPECT_THROW(joined.withOptions(o), Error);
  // Without depth the joined pipeline fails with the RGB-D pipeline's reason, as without the SIFT forest.
  RgbdFrame no_depth = synthetic().test.front();
  no_depth.depth = cv::Mat();
  const RelocalizationResult r = joined.relocalize(no_depth);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure_reason.find("depth"), std::string::npos) << r.failure_reason;
}

// With a map (the verifier), the SIFT forest gives a pose of its own, a candidate the verifier weighs beside the
// forest's: it runs where the forest gives no pose or a weak one (verifier_sift_below_share), and its correspondences
// stay out of the forest's RANSAC. sift_candidate 0 joins them as without a map.
TEST(RgbdWithSift, TheSiftForestIsACandidateOfTheVerifier) {
  auto sift = std::make_shared<const RgbForest>(syntheticForest());
  MapCloudBuilder builder;
  for (const RgbdFrame& f : synthetic().train) builder.add(f, f.world_from_camera);
  const auto map = std::make_shared<const MapRefiner>(builder.cloud());
  RgbdRelocalizerOptions few;  // 30 forest pixels: the forest alone places few frames (the test above)
  few.num_pixels = 30;
  EXPECT_EQ(few.sift_candidate, 1) << "the default";
  const RgbdRelocalizer verified(syntheticRgbdForest(), few, sift, nullptr, map);
  RgbdRelocalizerOptions joined_options = few;
  joined_options.sift_candidate = 0;
  const RgbdRelocalizer joined(syntheticRgbdForest(), joined_options, sift, nullptr, map);
  RgbdRelocalizerOptions never = few;
  never.verifier.sift_below_share = 0.0;
  const RgbdRelocalizer forest_first(syntheticRgbdForest(), never, sift, nullptr, map);
  std::vector<FrameEvaluation> evals;
  int from_sift = 0, sift_ran = 0;
  for (const RgbdFrame& f : synthetic().test) {
    const RelocalizationResult r = verified.relocalize(f);
    const PoseCandidate* forest_candidate = nullptr;
    bool sift_candidate = false;
    for (const PoseCandidate& c : r.candidates) {
      if (c.source == "forest") forest_candidate = &c;
      if (c.source.rfind("sift", 0) == 0) {
        sift_candidate = true;
        if (c.chosen) ++from_sift;
      }
    }
    if (forest_candidate) EXPECT_LE(forest_candidate->inliers, 30) << "the keypoints do not join the forest's pixels";
    if (r.timings.sift_ms > 0.0) ++sift_ran;
    if (sift_candidate) {
      EXPECT_GT(r.timings.sift_ms, 0.0);
      EXPECT_TRUE(forest_candidate == nullptr || forest_candidate->map_share < few.verifier.sift_below_share)
          << "the SIFT forest runs only where the forest's pose is weak";
    }
    if (r.success) EXPECT_GE(r.map_share, few.verifier.min_share);
    evals.push_back(evaluateFrame(f, r));
    EXPECT_GT(joined.relocalize(f).correspondences, 30) << "sift_candidate 0: the keypoints join the RANSAC";
    const RelocalizationResult first = forest_first.relocalize(f);
    if (first.candidates.empty() || first.candidates[0].source != "forest") continue;  // no forest pose: it runs
    for (const PoseCandidate& c : first.candidates) EXPECT_NE(c.source.rfind("sift", 0), 0u) << "below share 0";
  }
  const EvaluationSummary s = summarize(evals);
  std::printf("synthetic, 30 forest pixels, SIFT candidate: %.1f %% within 5 cm / 5 deg, %d frames from the SIFT "
              "forest, it ran on %d of %zu, %d wrong\n",
              s.pct_5cm_5deg, from_sift, sift_ran, synthetic().test.size(), s.wrong_accepted);
  // Measured 32.5 % (18 poses from the SIFT forest, 0 wrong; 0 % from the 30 pixels alone, the test above). PnP on
  // its keypoints (sift_candidate 2) placed 82.5 % of these frames but accepted 3 poses 28-36 cm off, slid along the
  // scene's tiled planes, with as much of the frame explained as the right ones (0.66-0.72): depth at the keypoints
  // holds what the reprojection lets slide.
  EXPECT_GT(from_sift, 5);
  EXPECT_GE(s.pct_5cm_5deg, 25.0);
  EXPECT_EQ(s.wrong_accepted, 0);
  RgbdRelocalizerOptions pnp = few;
  pnp.sift_candidate = 2;
  const RgbdRelocalizer by_pnp(syntheticRgbdForest(), pnp, sift, nullptr, map);
  int pnp_candidates = 0;
  std::vector<FrameEvaluation> pnp_evals;
  for (const RgbdFrame& f : synthetic().test) {
    const RelocalizationResult r = by_pnp.relocalize(f);
    for (const PoseCandidate& c : r.candidates) pnp_candidates += c.source.rfind("sift", 0) == 0;
    pnp_evals.push_back(evaluateFrame(f, r));
  }
  const EvaluationSummary ps = summarize(pnp_evals);
  std::printf("synthetic, 30 forest pixels, SIFT candidate by PnP: %.1f %% within 5 cm / 5 deg, %d candidates, %d wrong\n",
              ps.pct_5cm_5deg, pnp_candidates, ps.wrong_accepted);
  EXPECT_GT(pnp_candidates, 0) << "sift_candidate 2: the RGB-only pipeline's pose is a candidate";
  EXPECT_EQ(ps.wrong_accepted, 0) << "the depth at the keypoints refuses the poses that slid";
  pnp.sift_candidate = 3;
  EXPECT_THROW(pnp.validate(), Error);
}

// openRelocalizer takes the SIFT forest from an RGB model file beside an RGB-D one, and says which file is of the
// wrong kind otherwise.
TEST(RgbdWithSift, OpenRelocalizerJoinsAnRgbModelToAnRgbdModelOnly) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "btrf_rgbd_with_sift";
  std::filesystem::create_directories(dir);
  const std::string rgbd = (dir / "scene.btrf").string(), rgb = (dir / "scene_rgb.btrf").string();
  saveForest(*syntheticRgbdForest(), rgbd);
  saveRgbForest(smallRgbForest(), rgb);
  const auto joined = openRelocalizer(rgbd, PipelineOptions{}, rgb);
  EXPECT_EQ(joined->kind(), ModelKind::kRgbd);
  EXPECT_NE(joined->describe().find("SIFT forest of 2 trees"), std::string::npos) << joined->describe();
  EXPECT_EQ(openRelocalizer(rgbd, PipelineOptions{})->describe().find("SIFT"), std::string::npos);
  const auto message = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { openRelocalizer(rgb, PipelineOptions{}, rgb); }).find("is an RGB model"), std::string::npos);
  EXPECT_NE(message([&] { openRelocalizer(rgbd, PipelineOptions{}, rgbd); }).find("is not an RGB model"),
            std::string::npos);
  EXPECT_NE(
      message([&] { openRelocalizer(rgbd, PipelineOptions{}, (dir / "missing.btrf").string()); }).find("cannot open"),
      std::string::npos);
  // The SIFT forest beside the model (btrf_train --sift-forest 1 writes scene.sift.btrf) joins it without a flag.
  EXPECT_EQ(siftForestPathFor(rgbd), (dir / "scene.sift.btrf").string());
  EXPECT_EQ(siftForestPathFor("/x/model"), "/x/model.sift.btrf");
  saveRgbForest(smallRgbForest(), siftForestPathFor(rgbd));
  EXPECT_NE(openRelocalizer(rgbd, PipelineOptions{})->describe().find("SIFT forest of 2 trees"), std::string::npos);
  {  // a corrupt one is an error that names it, not a model silently without it
    std::fstream f(siftForestPathFor(rgbd), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(40);
    f.put('\x5a').put('\x5a').put('\x5a');
  }
  const std::string corrupt = message([&] { openRelocalizer(rgbd, PipelineOptions{}); });
  EXPECT_NE(corrupt.find("the SIFT forest beside the model"), std::string::npos) << corrupt;
  std::filesystem::remove(siftForestPathFor(rgbd));
  EXPECT_EQ(openRelocalizer(rgbd, PipelineOptions{})->describe().find("SIFT"), std::string::npos);
  std::filesystem::remove_all(dir);
}
