// The calibrated pose covariance (geometry/pose_uncertainty.h), its fit, its place in the model files and the
// cross-validation that fits it at training time (pipeline/calibration.h).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "btrf/forest/tree_codec.h"
#include "btrf/forest/trainer.h"
#include "btrf/geometry/pose_uncertainty.h"
#include "btrf/pipeline/calibration.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/synthetic/synthetic.h"

using namespace btrf;

namespace {

Covariance6d randomSpd(std::mt19937_64& rng, double scale) {
  std::normal_distribution<double> g(0.0, 1.0);
  Covariance6d m;
  for (int i = 0; i < 36; ++i) m(i / 6, i % 6) = g(rng);
  return scale * (m * m.transpose() / 6.0 + 0.2 * Covariance6d::Identity());
}

Pose poseAt(const Eigen::Vector3d& t, double yaw) {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  p.translation() = t;
  return p;
}

// The estimate whose error vector (poseErrorVector) against `truth` is e.
Pose perturbed(const Pose& truth, const Vector6d& e) {
  Pose est = Pose::Identity();
  const double angle = e.tail<3>().norm();
  const Eigen::Matrix3d r_err =
      angle > 0 ? Eigen::AngleAxisd(angle, e.tail<3>() / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
  est.linear() = r_err.transpose() * truth.linear();
  est.translation() = truth.translation() - e.head<3>();
  return est;
}

// Samples whose errors follow `truth_calibration` applied to random Gauss-Newton covariances of ~1 mm / 0.05 deg.
std::vector<CalibrationSample> simulated(const PoseCalibration& truth_calibration, int count, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> inliers(500, 4000);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<CalibrationSample> out;
  for (int i = 0; i < count; ++i) {
    CalibrationSample s;
    s.gauss_newton = randomSpd(rng, 1e-6);
    s.inliers = inliers(rng);
    const Pose truth = poseAt({u(rng), u(rng), 1.0 + 0.2 * u(rng)}, u(rng));
    const Covariance6d cov = covarianceForPosition(
        calibratedCovariance(s.gauss_newton, s.inliers, truth.translation(), truth_calibration), truth.translation());
    const Eigen::LLT<Covariance6d> llt(cov);
    Vector6d z;
    for (int k = 0; k < 6; ++k) z[k] = g(rng);
    s.truth = truth.matrix();
    s.estimate = perturbed(truth, llt.matrixL() * z);
    out.push_back(s);
  }
  return out;
}

PoseCalibration someCalibration() {
  PoseCalibration c;
  c.effective_inliers = 30.0;
  c.floor_translation_m = 0.004;
  c.floor_rotation_deg = 0.3;
  return c;
}

}  // namespace

TEST(PoseUncertainty, PositionFormAndBackAreInverses) {
  std::mt19937_64 rng(1);
  const Covariance6d world = randomSpd(rng, 1.0);
  const Eigen::Vector3d c(0.7, -1.2, 2.5);
  const Covariance6d position = covarianceForPosition(world, c);
  EXPECT_FALSE(position.isApprox(world));
  EXPECT_TRUE(worldSideFromPosition(position, c).isApprox(world, 1e-12));
}

TEST(PoseUncertainty, NoneIsTheGaussNewtonCovarianceAndTheModelInflatesAndAddsFloors) {
  std::mt19937_64 rng(2);
  const Covariance6d gn = randomSpd(rng, 1e-6);
  const Eigen::Vector3d c(1.0, 2.0, 0.5);
  EXPECT_TRUE(calibratedCovariance(gn, 3000, c, PoseCalibration::none()).isApprox(gn, 1e-12));
  const PoseCalibration k = someCalibration();
  const Covariance6d cal = covarianceForPosition(calibratedCovariance(gn, 3000, c, k), c);
  Covariance6d expected = 100.0 * covarianceForPosition(gn, c);  // 3000 inliers count as 30
  const double fr = 0.3 * M_PI / 180.0;
  for (int i = 0; i < 3; ++i) {
    expected(i, i) += 0.004 * 0.004;
    expected(i + 3, i + 3) += fr * fr;
  }
  EXPECT_TRUE(cal.isApprox(expected, 1e-9));
  // Fewer inliers than effective_inliers: no shrinking below Gauss-Newton, only the floors.
  const Covariance6d few = covarianceForPosition(calibratedCovariance(gn, 10, c, k), c);
  EXPECT_NEAR(few(0, 0), covarianceForPosition(gn, c)(0, 0) + 0.004 * 0.004, 1e-15);
}

TEST(PoseUncertainty, NeesOfAKnownError) {
  const Pose truth = poseAt({0.5, -0.3, 1.2}, 0.4);
  Vector6d e;
  e << 0.01, -0.02, 0.0, 0.002, 0.0, -0.004;
  const Pose est = perturbed(truth, e);
  EXPECT_TRUE(poseErrorVector(est, truth.matrix()).isApprox(e, 1e-9));
  Covariance6d position = Covariance6d::Zero();
  position.diagonal() << 1e-4, 1e-4, 1e-4, 4e-6, 4e-6, 4e-6;  // 1 cm, 2 mrad
  const PoseNees n = poseNees(est, worldSideFromPosition(position, est.translation()), truth.matrix());
  EXPECT_NEAR(n.position, 1.0 + 4.0, 1e-6);
  EXPECT_NEAR(n.rotation, 1.0 + 4.0, 1e-6);
  EXPECT_NEAR(n.full, 10.0, 1e-6);
  EXPECT_TRUE(n.inside95());
  EXPECT_TRUE(std::isinf(poseNees(est, Covariance6d::Zero(), truth.matrix()).full));
}

TEST(PoseUncertainty, FitRecoversACalibrationThatHoldsOnFreshSamples) {
  const PoseCalibration truth = someCalibration();
  const PoseCalibration fit = fitPoseCalibration(simulated(truth, 300, 3));
  EXPECT_EQ(fit.fitted_poses, 300);
  EXPECT_GT(fit.effective_inliers, truth.effective_inliers / 2);
  EXPECT_LT(fit.effective_inliers, truth.effective_inliers * 2);
  // On other samples of the same kind, NEES follows its chi-square distribution.
  std::vector<double> position;
  int inside = 0;
  const auto fresh = simulated(truth, 400, 4);
  for (const CalibrationSample& s : fresh) {
    const PoseNees n =
        poseNees(s.estimate, calibratedCovariance(s.gauss_newton, s.inliers, s.estimate.translation(), fit), s.truth);
    position.push_back(n.position);
    inside += n.inside95();
  }
  std::nth_element(position.begin(), position.begin() + 200, position.end());
  EXPECT_GT(position[200], 0.7 * kChi2Median3);
  EXPECT_LT(position[200], 1.4 * kChi2Median3);
  EXPECT_GT(inside, 0.90 * 400);
  EXPECT_LT(inside, 0.99 * 400);
  // The Gauss-Newton covariance alone is far too confident on the same samples.
  int inside_none = 0;
  for (const CalibrationSample& s : fresh) inside_none += poseNees(s.estimate, s.gauss_newton, s.truth).inside95();
  EXPECT_LT(inside_none, 0.5 * 400);
}

TEST(PoseUncertainty, FitNeedsFiveSamplesAndValidateRejectsBadNumbers) {
  EXPECT_THROW(fitPoseCalibration(simulated(someCalibration(), 4, 5)), Error);
  PoseCalibration bad = someCalibration();
  bad.floor_translation_m = -1.0;
  EXPECT_THROW(bad.validate(), Error);
  bad = someCalibration();
  bad.effective_inliers = std::nan("");
  EXPECT_THROW(bad.validate(), Error);
  EXPECT_NO_THROW(PoseCalibration::defaultFit().validate());
}

TEST(PoseUncertainty, ModelFileKeepsTheCalibrationAndRejectsABadOne) {
  SyntheticSceneOptions so;
  so.width = 160;
  so.height = 120;
  so.focal_px = 146.25;
  so.frames = 6;
  const SyntheticScene scene(so);
  std::vector<RgbdFrame> frames;
  for (int i = 0; i < scene.frameCount(); ++i) frames.push_back(scene.render(i));
  TrainingOptions o;
  o.num_trees = 1;
  o.pixels_per_frame = 200;
  o.max_depth = 8;
  Forest forest = trainForest(frames, o);
  EXPECT_EQ(forest.poseCalibration().effective_inliers, PoseCalibration::defaultFit().effective_inliers);
  PoseCalibration c = someCalibration();
  c.fitted_poses = 42;
  c.fitted_median_position_nees = 2.1;
  c.fitted_inside_95_pct = 93.5;
  c.fitted_inlier_ratio_p5 = 0.345;
  c.fitted_inliers_p5 = 123.0;
  forest.setPoseCalibration(c);
  std::vector<uint8_t> bytes = serializeForest(forest);
  const Forest loaded = deserializeForest(bytes);
  EXPECT_EQ(loaded.poseCalibration().effective_inliers, 30.0);
  EXPECT_EQ(loaded.poseCalibration().floor_rotation_deg, 0.3);
  EXPECT_EQ(loaded.poseCalibration().fitted_poses, 42);
  EXPECT_EQ(loaded.poseCalibration().fitted_inside_95_pct, 93.5);
  EXPECT_EQ(loaded.poseCalibration().fitted_inlier_ratio_p5, 0.345);
  EXPECT_EQ(loaded.poseCalibration().fitted_inliers_p5, 123.0);
  // A negative floor in the record (offset: options and camera), re-sealed: a corrupt file, not a crash.
  const size_t at = 24 + 8 * 4 + 8 + 4 + 8 + 8 + 3 * 4 + 4 * 8 + 2 * 4 + 8;
  const double negative = -0.5;
  std::memcpy(bytes.data() + at, &negative, 8);
  const uint64_t h = payloadChecksum(bytes.data() + 24, bytes.size() - 32);
  std::memcpy(bytes.data() + bytes.size() - 8, &h, 8);
  try {
    deserializeForest(bytes, "bad.btrf");
    FAIL() << "accepted a negative calibration floor";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pose calibration"), std::string::npos) << e.what();
  }
  // Format 4 (the record without fitted_inliers_p5) and format 3 files (without fitted_inlier_ratio_p5 too) load
  // with the missing fields 0 and the rest the same.
  const std::vector<uint8_t> now = serializeForest(forest);
  const size_t record_at = 24 + 8 * 4 + 8 + 4 + 8 + 8 + 3 * 4 + 4 * 8 + 2 * 4;
  const auto older = [&](uint32_t version, size_t record_bytes) {
    std::vector<uint8_t> b(now.begin(), now.begin() + record_at + record_bytes);
    b.insert(b.end(),
             now.begin() + record_at + kPoseCalibrationBytes + kNoRegistrationBytes + kNoKeypointMapBytes +
                 kMapRefinementFlagBytes,
             now.end());
    const uint64_t size = b.size() - 32;
    std::memcpy(b.data() + 8, &version, 4);
    std::memcpy(b.data() + 16, &size, 8);
    const uint64_t checksum = payloadChecksum(b.data() + 24, b.size() - 32);
    std::memcpy(b.data() + b.size() - 8, &checksum, 8);
    return deserializeForest(b, "v" + std::to_string(version) + ".btrf");
  };
  const Forest v4 = older(4, kPoseCalibrationBytesBefore5);
  EXPECT_EQ(v4.poseCalibration().fitted_inlier_ratio_p5, 0.345);
  EXPECT_EQ(v4.poseCalibration().fitted_inliers_p5, 0.0);
  const Forest old = older(3, kPoseCalibrationBytesBefore4);
  EXPECT_EQ(old.poseCalibration().fitted_inlier_ratio_p5, 0.0);
  EXPECT_EQ(old.poseCalibration().fitted_inliers_p5, 0.0);
  EXPECT_EQ(old.poseCalibration().fitted_inside_95_pct, 93.5);
  EXPECT_EQ(old.trees().size(), forest.trees().size());
  Forest expected = forest;
  c.fitted_inlier_ratio_p5 = 0.0;
  c.fitted_inliers_p5 = 0.0;
  expected.setPoseCalibration(c);
  EXPECT_EQ(serializeForest(old), serializeForest(expected)) << "a format 3 file re-saved is today's file";
}

TEST(Calibration, HeldOutBlocksAreSpreadAndTheFitComesFromLeftOutFrames) {
  CalibrationOptions o;
  EXPECT_EQ(heldOutBlocks(o), (std::vector<int>{0, 2, 4}));
  o.folds = 2;
  EXPECT_EQ(heldOutBlocks(o), (std::vector<int>{1, 3}));
  o.folds = 1;
  EXPECT_EQ(heldOutBlocks(o), (std::vector<int>{2}));
  o.folds = 5;
  EXPECT_EQ(heldOutBlocks(o), (std::vector<int>{0, 1, 2, 3, 4}));
  o.folds = 6;
  EXPECT_THROW(o.validate(), Error);

  SyntheticSceneOptions so;
  so.width = 320;
  so.height = 240;
  so.focal_px = 292.5;
  so.frames = 60;
  so.block = 10;
  const SyntheticScene scene(so);
  std::vector<RgbdFrame> frames;  // one recording of 60 frames: the left-out ones lie between training ones
  for (int i = 0; i < scene.frameCount(); ++i) frames.push_back(scene.render(i));
  TrainingOptions t;
  t.num_trees = 2;
  t.pixels_per_frame = 1500;
  t.max_offset_pm = 65.f;
  t.wht.patch_size_pm = 32.f;
  CalibrationOptions c;
  c.run = 4;
  std::vector<std::string> messages;
  const CalibrationReport r = calibrateRgbdByCrossValidation(frames, t, RgbdRelocalizerOptions{}, c,
                                                             [&](const std::string& m) { messages.push_back(m); });
  EXPECT_EQ(messages.size(), 3u);
  EXPECT_EQ(r.frames_relocalized, 12);  // 3 folds x 4 left-out frames
  EXPECT_GE(r.poses, 5);
  EXPECT_EQ(r.calibration.fitted_poses, r.poses);
  EXPECT_NO_THROW(r.calibration.validate());
  EXPECT_LE(r.correct_poses, r.poses);
  EXPECT_EQ(r.calibration.fitted_inlier_ratio_p5, 0.0) << "12 left-out frames are too few for a percentile";

  // The pipeline publishes the model's calibration of its Gauss-Newton covariance.
  auto forest = std::make_shared<Forest>(trainForest(frames, t));
  forest->setPoseCalibration(r.calibration);
  const RgbdRelocalizer relocalizer(forest, RgbdRelocalizerOptions{});
  const RelocalizationResult result = relocalizer.relocalize(scene.render(0));
  ASSERT_TRUE(result.success) << result.failure_reason;
  EXPECT_TRUE(result.covariance.isApprox(calibratedCovariance(result.gauss_newton_covariance, result.inliers,
                                                              result.world_from_camera.translation(), r.calibration)));
  EXPECT_FALSE(result.covariance.isApprox(result.gauss_newton_covariance));

  // The model's cross-validated inlier ratio raises the acceptance bar to min_inlier_ratio_cv_factor times it.
  PoseCalibration k = r.calibration;
  k.fitted_inlier_ratio_p5 = std::min(1.0, 0.9 * result.inlier_ratio / 0.5);  // the bar just below this pose
  forest->setPoseCalibration(k);
  const RelocalizationResult kept = RgbdRelocalizer(forest, RgbdRelocalizerOptions{}).relocalize(scene.render(0));
  EXPECT_TRUE(kept.success) << kept.failure_reason;
  k.fitted_inlier_ratio_p5 = std::min(1.0, 1.1 * result.inlier_ratio / 0.5);  // the bar just above it
  forest->setPoseCalibration(k);
  const RelocalizationResult rejected = RgbdRelocalizer(forest, RgbdRelocalizerOptions{}).relocalize(scene.render(0));
  EXPECT_FALSE(rejected.success);
  EXPECT_NE(rejected.failure_reason.find("min_inlier_ratio_cv_factor"), std::string::npos) << rejected.failure_reason;
  EXPECT_TRUE(rejected.world_from_camera.isApprox(result.world_from_camera)) << "the same pose, rejected";
  RgbdRelocalizerOptions off;
  off.min_inlier_ratio_cv_factor = 0.0;
  EXPECT_TRUE(RgbdRelocalizer(forest, off).relocalize(scene.render(0)).success);
  off.min_inlier_ratio_cv_factor = 1.5;
  EXPECT_THROW(RgbdRelocalizer(forest, off), Error);
}
