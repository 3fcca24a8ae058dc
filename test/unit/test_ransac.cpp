// Kabsch solver, the preemptive RANSAC driver (mock estimator and the Kabsch estimator), covariance.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "btrf/ransac/kabsch.h"
#include "btrf/ransac/kabsch_estimator.h"
#include "btrf/ransac/preemptive_ransac.h"
#include "btrf/ransac/within_prior.h"
#include "btrf/pipeline/rgbd_relocalizer.h"

using namespace btrf;

namespace {

Pose randomPose(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  Pose p = Pose::Identity();
  p.linear() = q.toRotationMatrix();
  p.translation() = Eigen::Vector3d(n(rng), n(rng), n(rng));
  return p;
}

Eigen::Matrix3Xd randomPoints(std::mt19937_64& rng, int n) {
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  Eigen::Matrix3Xd m(3, n);
  for (int i = 0; i < n; ++i) m.col(i) = Eigen::Vector3d(u(rng), u(rng), 1.0 + std::fabs(u(rng)));
  return m;
}

// A mock estimator: the model is a number, a data item an inlier when within 0.5 of it.
struct MockEstimator {
  using Model = double;
  static constexpr int kSampleSize = 1;
  std::vector<double> data;
  mutable int refits = 0;
  bool degenerate = false;
  size_t numSampleable() const { return data.size(); }
  size_t numData() const { return data.size(); }
  bool solveMinimal(const size_t* s, Model* m) const {
    *m = data[s[0]];
    return !degenerate;
  }
  bool isInlier(const Model& m, size_t i) const { return std::fabs(m - data[i]) < 0.5; }
  bool refit(const std::vector<size_t>& in, Model* m) const {
#pragma omp atomic
    ++refits;
    if (in.empty()) return false;
    double s = 0;
    for (size_t i : in) s += data[i];
    *m = s / in.size();
    return true;
  }
};

}  // namespace

TEST(Kabsch, RecoversExactPoseFromMinimalAndOverdeterminedSets) {
  std::mt19937_64 rng(3);
  for (int n : {3, 4, 100}) {
    const Pose truth = randomPose(rng);
    const Eigen::Matrix3Xd cam = randomPoints(rng, n);
    const Eigen::Matrix3Xd world = truth * cam;
    Pose est;
    ASSERT_EQ(solveKabsch(cam, world, &est), 1);
    EXPECT_LT((est.matrix() - truth.matrix()).norm(), 1e-9) << n << " points";
  }
}

TEST(Kabsch, DegenerateSamplesYieldNoSolution) {
  Pose est;
  Eigen::Matrix3Xd two(3, 2);
  two << 0, 1, 0, 0, 1, 1;
  EXPECT_EQ(solveKabsch(two, two, &est), 0);
  Eigen::Matrix3Xd line(3, 4);
  line << 0, 1, 2, 3, 0, 1, 2, 3, 1, 1, 1, 1;  // collinear
  EXPECT_EQ(solveKabsch(line, line, &est), 0);
  Eigen::Matrix3Xd same = Eigen::Matrix3Xd::Ones(3, 5);  // coincident
  EXPECT_EQ(solveKabsch(same, same, &est), 0);
  EXPECT_EQ(solveKabsch(Eigen::Matrix3Xd::Random(3, 5), Eigen::Matrix3Xd::Random(3, 4), &est), 0);
}

TEST(PreemptiveRansac, MockHalvesHypothesesEachRound) {
  MockEstimator est;
  for (int i = 0; i < 4000; ++i) est.data.push_back(i % 10 < 6 ? 5.0 : 100.0 + i);
  PreemptiveRansacOptions o;
  o.num_hypotheses = 64;
  o.batch_size = 50;
  o.refine_iterations = 0;
  const auto r = preemptiveRansac(est, o);
  ASSERT_TRUE(r.success);
  EXPECT_EQ(r.hypotheses, 64);
  EXPECT_EQ(r.rounds, 6);  // 64 -> 32 -> 16 -> 8 -> 4 -> 2 -> 1
  EXPECT_NEAR(r.model, 5.0, 1e-12);
  EXPECT_EQ(est.refits, 32 + 16 + 8 + 4 + 2 + 1);  // survivors refit after every round
  EXPECT_EQ(r.inliers.size(), 2400u);
}

TEST(PreemptiveRansac, MockStopsWhenDataIsExhausted) {
  MockEstimator est;
  for (int i = 0; i < 30; ++i) est.data.push_back(i < 20 ? 1.0 : 50.0 + i);
  PreemptiveRansacOptions o;
  o.num_hypotheses = 1024;
  o.batch_size = 10;
  const auto r = preemptiveRansac(est, o);
  ASSERT_TRUE(r.success);
  EXPECT_EQ(r.rounds, 3);  // 30 items in batches of 10
  EXPECT_NEAR(r.model, 1.0, 1e-12);
}

TEST(PreemptiveRansac, DegenerateEstimatorFailsWithReason) {
  MockEstimator est;
  est.data = {1, 2, 3};
  est.degenerate = true;
  const auto r = preemptiveRansac(est, PreemptiveRansacOptions{});
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure_reason.find("no valid hypothesis"), std::string::npos);
  MockEstimator empty;
  EXPECT_FALSE(preemptiveRansac(empty, PreemptiveRansacOptions{}).success);
}

namespace {

struct KabschProblem {
  Pose truth;
  std::vector<Eigen::Vector3f> camera, world;
};

// n pixels, per_pixel predictions each; a fraction of pixels has all predictions wrong, and every pixel
// but the true one of an inlier pixel is wrong too.
KabschProblem makeProblem(int n, int per_pixel, double outliers, double noise, uint64_t seed) {
  std::mt19937_64 rng(seed);
  KabschProblem p;
  p.truth = randomPose(rng);
  const Eigen::Matrix3Xd cam = randomPoints(rng, n);
  std::uniform_real_distribution<double> u(0, 1), far(-5, 5);
  std::normal_distribution<double> g(0, noise);
  for (int i = 0; i < n; ++i) {
    p.camera.push_back(cam.col(i).cast<float>());
    const bool outlier = u(rng) < outliers;
    const int good = static_cast<int>(u(rng) * per_pixel);
    for (int k = 0; k < per_pixel; ++k) {
      Eigen::Vector3d w = p.truth * cam.col(i).eval() + Eigen::Vector3d(g(rng), g(rng), g(rng));
      if (outlier || k != good) w = Eigen::Vector3d(far(rng), far(rng), far(rng));
      p.world.push_back(w.cast<float>());
    }
  }
  return p;
}

}  // namespace

TEST(PreemptiveRansac, KabschWithFortyPercentOutliersIsExactAndDeterministic) {
  const KabschProblem p = makeProblem(2000, 1, 0.4, 0.0, 11);
  KabschEstimator est(p.camera, p.world, 1, KabschEstimatorOptions{});
  PreemptiveRansacOptions o;
  o.threads = 1;
  const auto a = preemptiveRansac(est, o);
  o.threads = 2;
  const auto b = preemptiveRansac(est, o);
  ASSERT_TRUE(a.success);
  EXPECT_LT((a.model.matrix() - p.truth.matrix()).norm(), 1e-5);
  EXPECT_EQ(a.model.matrix(), b.model.matrix());  // same seed, any thread count: same result
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_NEAR(static_cast<double>(a.inliers.size()) / 2000.0, 0.6, 0.05);
}

TEST(PreemptiveRansac, KabschUsesNearestOfSeveralPredictionsPerPixel) {
  const KabschProblem p = makeProblem(3000, 5, 0.3, 0.01, 5);
  KabschEstimator est(p.camera, p.world, 5, KabschEstimatorOptions{});
  const auto r = preemptiveRansac(est, PreemptiveRansacOptions{});
  ASSERT_TRUE(r.success);
  EXPECT_LT((r.model.translation() - p.truth.translation()).norm(), 0.005);
  EXPECT_GT(r.inliers.size(), 1800u);
}

TEST(PreemptiveRansac, KabschEstimatorRejectsNonRigidSamples) {
  std::vector<Eigen::Vector3f> cam = {{0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  std::vector<Eigen::Vector3f> world = {{0, 0, 0}, {3, 0, 0}, {0, 1, 0}};  // stretched
  KabschEstimator est(cam, world, 1, KabschEstimatorOptions{});
  const size_t sample[3] = {0, 1, 2};
  Pose m;
  EXPECT_FALSE(est.solveMinimal(sample, &m));
  world[1] = {1, 0, 0};
  EXPECT_TRUE(est.solveMinimal(sample, &m));
  EXPECT_THROW(KabschEstimator(cam, world, 2, KabschEstimatorOptions{}), std::runtime_error);
}

TEST(PoseCovariance, GrowsWithInlierNoise) {
  std::mt19937_64 rng(8);
  const Pose truth = randomPose(rng);
  const Eigen::Matrix3Xd cam = randomPoints(rng, 500);
  std::normal_distribution<double> g(0, 1);
  double traces[2];
  int k = 0;
  for (double noise : {0.002, 0.02}) {
    Eigen::Matrix3Xd world = truth * cam;
    for (int i = 0; i < world.cols(); ++i) world.col(i) += noise * Eigen::Vector3d(g(rng), g(rng), g(rng));
    Pose est;
    ASSERT_EQ(solveKabsch(cam, world, &est), 1);
    const auto cov = rigidPoseCovariance(est, cam, world);
    EXPECT_TRUE(cov.allFinite());
    EXPECT_GT(cov.diagonal().minCoeff(), 0.0);
    traces[k++] = cov.trace();
  }
  EXPECT_GT(traces[1], 50.0 * traces[0]);  // variance scales with noise^2 (100x here)
}

// The same for Kabsch: 60 % of the pixels predict a copy of the scene 1 m along x, 40 % the true points. RANSAC
// alone takes the copy; within a prior at the truth (10 cm, 5 deg) the truth; within a prior far from both nothing.
TEST(PreemptiveRansac, KabschWithinPriorDrawsNoHypothesisOutsideThePrior) {
  const KabschProblem p = makeProblem(1000, 1, 0.0, 0.0, 23);
  std::vector<Eigen::Vector3f> world = p.world;
  for (size_t i = 0; i < world.size(); ++i)
    if (i % 5 < 3) world[i] += Eigen::Vector3f(1.0f, 0.0f, 0.0f);
  PreemptiveRansacOptions o;
  o.num_hypotheses = 128;
  const auto offset = [&](const Pose& world_from_camera) {
    return (world_from_camera.translation() - p.truth.translation()).norm();
  };
  const auto free = preemptiveRansac(WithinPrior<KabschEstimator>(nullptr, p.camera, world, 1, KabschEstimatorOptions{}), o);
  ASSERT_TRUE(free.success) << free.failure_reason;
  EXPECT_NEAR(offset(free.model), 1.0, 1e-3) << "without a prior the copy (more pixels) wins";

  PosePrior prior;
  prior.world_from_camera = p.truth;
  prior.covariance.setZero();
  prior.covariance.diagonal() << 0.01, 0.01, 0.01, std::pow(5 * M_PI / 180, 2), std::pow(5 * M_PI / 180, 2),
      std::pow(5 * M_PI / 180, 2);
  const auto within = preemptiveRansac(WithinPrior<KabschEstimator>(&prior, p.camera, world, 1, KabschEstimatorOptions{}), o);
  ASSERT_TRUE(within.success) << within.failure_reason;
  EXPECT_LT(offset(within.model), 1e-3) << "within the prior at the truth, the truth wins";

  prior.world_from_camera.translation() += Eigen::Vector3d(0.0, 3.0, 0.0);
  const auto outside = preemptiveRansac(WithinPrior<KabschEstimator>(&prior, p.camera, world, 1, KabschEstimatorOptions{}), o);
  EXPECT_FALSE(outside.success);
  EXPECT_EQ(outside.hypotheses, 0);
}
