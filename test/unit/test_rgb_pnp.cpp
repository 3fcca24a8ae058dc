// P3P (cv::solveP3P), the PnP estimator in the preemptive RANSAC driver, refinement and covariance.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "btrf/ransac/p3p.h"
#include "btrf/ransac/pnp_estimator.h"
#include "btrf/ransac/preemptive_ransac.h"
#include "btrf/ransac/within_prior.h"

using namespace btrf;

namespace {

CameraModel testCamera() {
  CameraModel c;
  c.fx = c.fy = 525.0;
  c.cx = 320.0;
  c.cy = 240.0;
  return c;
}

// A camera_from_world pose looking at the points near the world origin from about 3 m.
Pose randomCameraFromWorld(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  Pose p = Pose::Identity();
  p.linear() = q.toRotationMatrix();
  p.translation() = Eigen::Vector3d(0.2 * n(rng), 0.2 * n(rng), 3.0 + 0.2 * n(rng));
  return p;
}

// Points in a 2 m cube around the origin that project into the image.
void makeScene(std::mt19937_64& rng, const Pose& c_from_w, int n, std::vector<Eigen::Vector3d>* world,
               std::vector<Eigen::Vector2d>* pixels) {
  const CameraModel cam = testCamera();
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  world->clear();
  pixels->clear();
  while (static_cast<int>(world->size()) < n) {
    const Eigen::Vector3d w(u(rng), u(rng), u(rng));
    const Eigen::Vector3d c = c_from_w * w;
    const Eigen::Vector2d px = cam.project(c);
    if (c.z() < 0.5 || px.x() < 0 || px.y() < 0 || px.x() > 639 || px.y() > 479) continue;
    world->push_back(w);
    pixels->push_back(px);
  }
}

double poseDistance(const Pose& a, const Pose& b) {
  return (a.matrix() - b.matrix()).norm();
}

}  // namespace

TEST(P3P, ExactMinimalSampleHasTheTruthAmongItsSolutions) {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Pose truth = randomCameraFromWorld(rng);
    std::vector<Eigen::Vector3d> w;
    std::vector<Eigen::Vector2d> px;
    makeScene(rng, truth, 3, &w, &px);
    std::vector<Pose> solutions;
    const int n = solveP3P({w[0], w[1], w[2]}, {px[0], px[1], px[2]}, testCamera(), &solutions);
    ASSERT_GE(n, 1);
    ASSERT_LE(n, 4);
    double best = 1e9;
    for (const Pose& s : solutions) best = std::min(best, poseDistance(s, truth));
    EXPECT_LT(best, 1e-6) << "trial " << trial;
  }
}

TEST(P3P, DegenerateSamplesYieldNoSolution) {
  std::vector<Pose> solutions;
  const CameraModel cam = testCamera();
  // Collinear world points.
  EXPECT_EQ(
      solveP3P({Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(1, 0, 3), Eigen::Vector3d(2, 0, 3)},
               {Eigen::Vector2d(320, 240), Eigen::Vector2d(495, 240), Eigen::Vector2d(670, 240)}, cam, &solutions),
      0);
  // Coincident world points.
  EXPECT_EQ(
      solveP3P({Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(1, 1, 3)},
               {Eigen::Vector2d(320, 240), Eigen::Vector2d(330, 240), Eigen::Vector2d(495, 415)}, cam, &solutions),
      0);
  // Two identical pixels.
  EXPECT_EQ(
      solveP3P({Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(1, 0, 3), Eigen::Vector3d(0, 1, 3)},
               {Eigen::Vector2d(320, 240), Eigen::Vector2d(320, 240), Eigen::Vector2d(320, 415)}, cam, &solutions),
      0);
  // Non-finite input.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(
      solveP3P({Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(1, 0, 3), Eigen::Vector3d(0, nan, 3)},
               {Eigen::Vector2d(320, 240), Eigen::Vector2d(495, 240), Eigen::Vector2d(320, 415)}, cam, &solutions),
      0);
  EXPECT_TRUE(solutions.empty());
}

TEST(PnpRefinement, OverdeterminedExactDataConvergesToTheTruth) {
  std::mt19937_64 rng(5);
  const Pose truth = randomCameraFromWorld(rng);
  std::vector<Eigen::Vector3d> w;
  std::vector<Eigen::Vector2d> px;
  makeScene(rng, truth, 50, &w, &px);
  // Start from a perturbed pose.
  Pose start = truth;
  start.translation() += Eigen::Vector3d(0.05, -0.03, 0.04);
  start.linear() = Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitY()).toRotationMatrix() * start.linear();
  ASSERT_TRUE(refinePnp(w, px, testCamera(), 50, &start));
  EXPECT_LT(poseDistance(start, truth), 1e-6);
  // Fewer than 4 points: no refinement.
  Pose unchanged = truth;
  EXPECT_FALSE(refinePnp({w[0], w[1], w[2]}, {px[0], px[1], px[2]}, testCamera(), 50, &unchanged));
}

TEST(PnpEstimator, MinimalSampleOfExactDataGivesTheTruthAndDuplicatesAreDegenerate) {
  std::mt19937_64 rng(6);
  const Pose truth = randomCameraFromWorld(rng);
  std::vector<Eigen::Vector3d> w;
  std::vector<Eigen::Vector2d> px;
  makeScene(rng, truth, 10, &w, &px);
  std::vector<Eigen::Vector2f> pixels;
  std::vector<Eigen::Vector3f> world;
  std::vector<int> first{0};
  for (size_t i = 0; i < w.size(); ++i) {
    pixels.push_back(px[i].cast<float>());
    world.push_back(w[i].cast<float>());
    first.push_back(static_cast<int>(world.size()));
  }
  const PnpEstimator est(pixels, world, first, testCamera(), {});
  const size_t sample[4] = {0, 3, 5, 8};
  Pose model;
  ASSERT_TRUE(est.solveMinimal(sample, &model));
  EXPECT_LT(poseDistance(model, truth), 1e-3);
  for (size_t i = 0; i < w.size(); ++i) EXPECT_TRUE(est.isInlier(model, i));
  const size_t twice[4] = {0, 3, 3, 8};  // the same keypoint twice
  EXPECT_FALSE(est.solveMinimal(twice, &model));
  EXPECT_THROW(PnpEstimator(pixels, world, {0, 1}, testCamera(), {}), Error);
}

TEST(PnpRansac, FiftyPercentOutliersRecoverThePose) {
  std::mt19937_64 rng(9);
  const Pose truth = randomCameraFromWorld(rng);
  std::vector<Eigen::Vector3d> w;
  std::vector<Eigen::Vector2d> px;
  makeScene(rng, truth, 400, &w, &px);
  std::normal_distribution<double> noise(0.0, 0.5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector2f> pixels;
  std::vector<Eigen::Vector3f> world;
  std::vector<int> first{0};
  for (size_t i = 0; i < w.size(); ++i) {
    const bool outlier = i % 2 == 1;  // 50 %
    const double dy = noise(rng);  // one statement each: the same draws with every compiler
    pixels.push_back((px[i] + Eigen::Vector2d(noise(rng), dy)).cast<float>());
    world.push_back(outlier ? Eigen::Vector3f(u(rng), u(rng), u(rng)) : w[i].cast<float>());
    first.push_back(static_cast<int>(world.size()));
  }
  PnpEstimatorOptions o;
  o.reprojection_threshold_px = 3.0;
  const PnpEstimator est(pixels, world, first, testCamera(), o);
  PreemptiveRansacOptions ro;
  ro.num_hypotheses = 256;
  ro.batch_size = 100;
  const auto result = preemptiveRansac(est, ro);
  ASSERT_TRUE(result.success) << result.failure_reason;
  const Pose est_w_from_c = result.model.inverse(), truth_w_from_c = truth.inverse();
  EXPECT_LT((est_w_from_c.translation() - truth_w_from_c.translation()).norm(), 0.01);
  const double angle = Eigen::AngleAxisd(est_w_from_c.linear().transpose() * truth_w_from_c.linear()).angle();
  EXPECT_LT(angle * 180 / M_PI, 0.2);
  size_t true_inliers = 0;
  for (size_t i : result.inliers) true_inliers += i % 2 == 0 ? 1 : 0;
  EXPECT_GE(true_inliers, 190u);
  EXPECT_LE(result.inliers.size() - true_inliers, 5u);  // random points rarely reproject within 3 px
  // Deterministic for the seed.
  const auto again = preemptiveRansac(est, ro);
  EXPECT_EQ(poseDistance(again.model, result.model), 0.0);
}

TEST(PnpRansac, AllOutliersOrTooFewPointsFailWithAReason) {
  std::vector<Eigen::Vector2f> pixels{{10, 10}, {100, 100}, {200, 50}};
  std::vector<Eigen::Vector3f> world{{0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  std::vector<int> first{0, 1, 2, 3};
  const PnpEstimator est(pixels, world, first, testCamera(), {});
  const auto result = preemptiveRansac(est, PreemptiveRansacOptions{});
  EXPECT_FALSE(result.success);
  EXPECT_FALSE(result.failure_reason.empty());
}

TEST(PnpCovariance, ShrinksWithMorePointsAndGrowsWithNoise) {
  std::mt19937_64 rng(21);
  const Pose truth = randomCameraFromWorld(rng);
  auto covFor = [&](int n, double sigma) {
    std::vector<Eigen::Vector3d> w;
    std::vector<Eigen::Vector2d> px;
    makeScene(rng, truth, n, &w, &px);
    std::normal_distribution<double> noise(0.0, sigma);
    for (auto& p : px) {
      const double dy = noise(rng);  // one statement each: the same draws with every compiler
      p += Eigen::Vector2d(noise(rng), dy);
    }
    Pose fit = truth;
    refinePnp(w, px, testCamera(), 50, &fit);
    return pnpPoseCovariance(fit, w, px, testCamera());
  };
  const auto small = covFor(50, 1.0), large = covFor(800, 1.0), noisy = covFor(800, 4.0);
  EXPECT_TRUE(small.allFinite());
  EXPECT_GT(small.trace(), large.trace());
  EXPECT_GT(noisy.trace(), 4.0 * large.trace());
  EXPECT_GT(small.diagonal().minCoeff(), 0.0);
  EXPECT_LT((small - small.transpose()).norm(), 1e-12);
}

// A scene with repeated structure: 60 % of the keypoints see a copy of the structure 1 m along x, which puts the
// camera 1 m off; 40 % see the true one. RANSAC alone takes the copy; within a prior at the truth (10 cm, 5 deg)
// it takes the truth; within a prior far from both it draws no hypothesis at all.
TEST(PnpRansac, WithinPriorDrawsNoHypothesisOutsideThePrior) {
  std::mt19937_64 rng(21);
  const Pose truth = randomCameraFromWorld(rng);
  std::vector<Eigen::Vector3d> w;
  std::vector<Eigen::Vector2d> px;
  makeScene(rng, truth, 300, &w, &px);
  const Eigen::Vector3d shift(1.0, 0.0, 0.0);
  std::vector<Eigen::Vector2f> pixels;
  std::vector<Eigen::Vector3f> world;
  std::vector<int> first{0};
  for (size_t i = 0; i < w.size(); ++i) {
    pixels.push_back(px[i].cast<float>());
    world.push_back((i % 5 < 3 ? w[i] + shift : w[i]).cast<float>());
    first.push_back(static_cast<int>(world.size()));
  }
  PnpEstimatorOptions o;
  o.reprojection_threshold_px = 3.0;
  PreemptiveRansacOptions ro;
  ro.num_hypotheses = 128;
  ro.batch_size = 100;
  const Pose truth_w_from_c = truth.inverse();
  const auto offset = [&](const Pose& camera_from_world) {
    return (camera_from_world.inverse().translation() - truth_w_from_c.translation()).norm();
  };
  const auto free = preemptiveRansac(WithinPrior<PnpEstimator>(nullptr, pixels, world, first, testCamera(), o), ro);
  ASSERT_TRUE(free.success) << free.failure_reason;
  EXPECT_NEAR(offset(free.model), 1.0, 0.01) << "without a prior the copy (more keypoints) wins";

  PosePrior prior;
  prior.world_from_camera = truth_w_from_c;
  prior.covariance.setZero();
  prior.covariance.diagonal() << 0.01, 0.01, 0.01, std::pow(5 * M_PI / 180, 2), std::pow(5 * M_PI / 180, 2),
      std::pow(5 * M_PI / 180, 2);
  const auto within = preemptiveRansac(WithinPrior<PnpEstimator>(&prior, pixels, world, first, testCamera(), o), ro);
  ASSERT_TRUE(within.success) << within.failure_reason;
  EXPECT_LT(offset(within.model), 0.01) << "within the prior at the truth, the truth wins";

  prior.world_from_camera.translation() += Eigen::Vector3d(0.0, 3.0, 0.0);
  const auto outside = preemptiveRansac(WithinPrior<PnpEstimator>(&prior, pixels, world, first, testCamera(), o), ro);
  EXPECT_FALSE(outside.success);
  EXPECT_EQ(outside.hypotheses, 0);
}
