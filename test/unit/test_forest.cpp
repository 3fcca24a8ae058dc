// Training objectives and prediction with backtracking (Algorithm 1).
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "btrf/forest/forest.h"
#include "btrf/forest/trainer.h"

using namespace btrf;

TEST(Objectives, BalanceObjectiveCountsOnly) {
  EXPECT_DOUBLE_EQ(balanceObjective(5, 5), 0.0);
  EXPECT_DOUBLE_EQ(balanceObjective(10, 0), 1.0);
  EXPECT_DOUBLE_EQ(balanceObjective(3, 1), 0.5);
  EXPECT_DOUBLE_EQ(balanceObjective(1, 3), 0.5);
}

TEST(Objectives, VarianceObjectiveOnHandMadeSets) {
  // Left {(0,0,0), (2,0,0)}: V = 1. Right {(10,0,0)}: V = 0. Q = 2/3 * 1 + 1/3 * 0.
  const Eigen::Vector3d ls(2, 0, 0), rs(10, 0, 0);
  EXPECT_NEAR(varianceObjective(2, ls, 4.0, 1, rs, 100.0), 2.0 / 3.0, 1e-12);
  // A split that separates two clusters perfectly scores 0; mixing them scores more.
  const Eigen::Vector3d a(0, 0, 0), b(20, 0, 0);
  EXPECT_NEAR(varianceObjective(2, a, 0.0, 2, b, 200.0), 0.0, 1e-12);
  EXPECT_GT(varianceObjective(2, Eigen::Vector3d(10, 0, 0), 100.0, 2, Eigen::Vector3d(10, 0, 0), 100.0), 24.0);
}

namespace {

// A full binary tree of the given depth whose features are always 0 (zero offset, same channel): the
// thresholds alone decide the path (f = 0 <= threshold goes left) and the margins |0 - threshold|.
Tree fullTree(int depth, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> thr(-1.f, 1.f), desc(0.f, 1.f);
  Tree t;
  t.nodes.resize((size_t(1) << (depth + 1)) - 1);
  const size_t first_leaf = (size_t(1) << depth) - 1;
  for (size_t n = 0; n < t.nodes.size(); ++n) {
    if (n < first_leaf) {
      t.nodes[n].threshold = thr(rng);
      t.nodes[n].child = static_cast<int32_t>(2 * n + 1);
    } else {
      const int32_t leaf = static_cast<int32_t>(n - first_leaf);
      t.nodes[n].child = TreeNode::leafChild(leaf);
      TreeLeaf l;
      l.position = Eigen::Vector3f(float(leaf), 0.f, 0.f);
      l.count = 16;  // samples, as a trained leaf holds (a count of 0 marks an empty leaf, never predicted)
      t.leaves.push_back(l);
    }
  }
  // Random descriptors inside the quantizer's range (DC in [0, 1], AC in [-0.15, 0.15]).
  std::uniform_real_distribution<float> ac(-0.15f, 0.15f);
  t.resetDescriptors();
  for (size_t l = 0; l < t.leaves.size(); ++l) {
    Descriptor d;
    for (int k = 0; k < kDescriptorSize; ++k) d[k] = isDcIndex(k) ? desc(rng) : ac(rng);
    t.setDescriptor(static_cast<int32_t>(l), d.data());
  }
  return t;
}

// Algorithm 1 for one pixel with N_max = n (and the DC weight of the descriptor distance).
int predictOne(const Forest& forest, const Tree& tree, const cv::Mat& img, PixelSample p, const float* q, int n,
               TreePrediction* out, float dc_weight = 0.f, float max_margin = std::numeric_limits<float>::infinity()) {
  PredictionOptions o;
  o.max_leaves = n;
  o.descriptor_dc_weight = dc_weight;
  o.max_margin = max_margin;
  QueryDescriptor qd;
  quantizeQuery(q, &qd);
  return forest.predictTree(tree, img, {p, 1.f / p.depth, &qd}, o, out);
}

}  // namespace

class Backtracking : public ::testing::TestWithParam<uint64_t> {};

TEST_P(Backtracking, OneLeafEqualsGreedyDescent) {
  const Tree tree = fullTree(6, GetParam());
  const Forest forest({tree}, TrainingOptions{}, CameraModel{});
  cv::Mat img(10, 10, CV_8UC3, cv::Scalar(9, 9, 9));
  Descriptor q;
  q.fill(0.5f);
  TreePrediction p;
  EXPECT_EQ(predictOne(forest, tree, img, {5, 5, 1.f}, q.data(), 1, &p), 1);
  EXPECT_EQ(p.leaf, tree.descend(img, {5, 5, 1.f}, 1.f));
}

TEST_P(Backtracking, AllLeavesEqualsBruteForce) {
  const Tree tree = fullTree(6, GetParam());
  const Forest forest({tree}, TrainingOptions{}, CameraModel{});
  cv::Mat img(10, 10, CV_8UC3, cv::Scalar(9, 9, 9));
  std::mt19937_64 rng(GetParam() + 100);
  std::uniform_real_distribution<float> u(0.f, 1.f), ac(-0.2f, 0.2f);
  Descriptor q;
  for (int k = 0; k < kDescriptorSize; ++k) q[k] = isDcIndex(k) ? u(rng) : ac(rng);
  QueryDescriptor qd;
  quantizeQuery(q.data(), &qd);
  int best = -1;
  double best_d = 1e30;
  for (size_t l = 0; l < tree.leaves.size(); ++l) {  // in double, from the stored (quantized) values
    double d = 0.0;
    for (int k = 0; k < kDescriptorSize; ++k)
      d += std::pow(double(tree.descriptorValue(l, k)) - qd.v[k] / double(descriptorScale(k)), 2.0);
    if (d < best_d) best_d = d, best = static_cast<int>(l);
  }
  TreePrediction p;
  const int n = static_cast<int>(tree.leaves.size());
  // Every leaf is reached: branches met in later traversals are queued too, not only the first path's.
  EXPECT_EQ(predictOne(forest, tree, img, {5, 5, 1.f}, q.data(), n, &p, 1.f), n);
  EXPECT_EQ(p.leaf, best);
  EXPECT_NEAR(p.distance, std::sqrt(best_d), 1e-5);
  EXPECT_FLOAT_EQ(p.point.x(), float(best));
  // Asking for more leaves than exist stops when the queue is empty.
  EXPECT_EQ(predictOne(forest, tree, img, {5, 5, 1.f}, q.data(), 10 * n, &p), n);
}

TEST_P(Backtracking, DcWeightZeroIgnoresMeanIntensity) {
  const Tree tree = fullTree(4, GetParam());
  const Forest forest({tree}, TrainingOptions{}, CameraModel{});
  cv::Mat img(10, 10, CV_8UC3, cv::Scalar(9, 9, 9));
  Descriptor q;
  q.fill(0.5f);
  TreePrediction a, b;
  predictOne(forest, tree, img, {5, 5, 1.f}, q.data(), 16, &a, 0.f);
  for (int c = 0; c < 3; ++c) q[c * kWhtPerChannel] += 7.f;  // a large change of the DC values only
  predictOne(forest, tree, img, {5, 5, 1.f}, q.data(), 16, &b, 0.f);
  EXPECT_EQ(a.leaf, b.leaf);
  EXPECT_FLOAT_EQ(a.distance, b.distance);
}

TEST_P(Backtracking, MaxMarginStopsAtTheFirstLargeMargin) {
  const Tree tree = fullTree(6, GetParam());  // margins |0 - threshold| lie in [0, 1]
  const Forest forest({tree}, TrainingOptions{}, CameraModel{});
  cv::Mat img(10, 10, CV_8UC3, cv::Scalar(9, 9, 9));
  Descriptor q;
  q.fill(0.5f);
  TreePrediction p;
  EXPECT_EQ(predictOne(forest, tree, img, {5, 5, 1.f}, q.data(), 64, &p, 0.f, 0.f), 1);   // margin 0: descent only
  EXPECT_EQ(predictOne(forest, tree, img, {5, 5, 1.f}, q.data(), 64, &p, 0.f, 2.f), 64);  // never exceeded
  const int some = predictOne(forest, tree, img, {5, 5, 1.f}, q.data(), 64, &p, 0.f, 0.5f);
  EXPECT_GE(some, 1);
  EXPECT_LE(some, 64);
}

TEST_P(Backtracking, MoreLeavesNeverIncreaseTheDistance) {
  const Tree tree = fullTree(5, GetParam());
  const Forest forest({tree}, TrainingOptions{}, CameraModel{});
  cv::Mat img(10, 10, CV_8UC3, cv::Scalar(9, 9, 9));
  Descriptor q;
  q.fill(0.3f);
  float last = 1e30f;
  for (int n = 1; n <= 32; ++n) {
    TreePrediction p;
    predictOne(forest, tree, img, {5, 5, 1.f}, q.data(), n, &p);
    if (n > 1) EXPECT_LE(p.distance, last);
    last = p.distance;
  }
}

// predictGroup (the queries' descents interleaved, backtrackGroup) gives each query exactly what predictTree gives
// it alone: the same leaf, distance and leaves examined, for calls of more and fewer queries than are in flight at a
// time, any N_max and margin. The tree's features probe a random image, so the queries take different paths and
// stop at different times.
TEST_P(Backtracking, GroupOfQueriesEqualsEachQueryAlone) {
  Tree tree = fullTree(8, GetParam());
  std::mt19937_64 rng(GetParam() + 200);
  std::uniform_real_distribution<float> offset(-12.f, 12.f), thr(-60.f, 60.f), u(0.f, 1.f), ac(-0.2f, 0.2f);
  for (TreeNode& n : tree.nodes) {
    if (n.isLeaf()) continue;
    n.feature = {offset(rng), offset(rng), static_cast<uint8_t>(rng() % 3), static_cast<uint8_t>(rng() % 3)};
    n.threshold = thr(rng);
  }
  const Forest forest({tree}, TrainingOptions{}, CameraModel{});
  cv::Mat img(40, 40, CV_8UC3);
  cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(255));
  // Calls of kCall queries: slots refilled as queries finish, and a last call with fewer queries than slots.
  constexpr int kQueries = 4 * Forest::kPredictionGroup + 3, kCall = 3 * Forest::kPredictionGroup - 1;
  std::vector<QueryDescriptor> descriptors(kQueries);
  std::vector<Forest::Query> queries(kQueries);
  for (int i = 0; i < kQueries; ++i) {
    Descriptor q;
    for (int k = 0; k < kDescriptorSize; ++k) q[k] = isDcIndex(k) ? u(rng) : ac(rng);
    quantizeQuery(q.data(), &descriptors[i]);
    const PixelSample p{static_cast<uint16_t>(rng() % 40), static_cast<uint16_t>(rng() % 40), 0.5f + u(rng)};
    queries[i] = {p, 1.f / p.depth, &descriptors[i]};
  }
  for (const int n_max : {1, 3, 16, 300}) {
    for (const float margin : {std::numeric_limits<float>::infinity(), 8.f}) {
      PredictionOptions o;
      o.max_leaves = n_max;
      o.max_margin = margin;
      std::vector<TreePrediction> alone(kQueries), grouped(kQueries);
      int examined_alone = 0;
      for (int i = 0; i < kQueries; ++i) examined_alone += forest.predictTree(tree, img, queries[i], o, &alone[i]);
      int examined_grouped = 0;
      for (int begin = 0; begin < kQueries; begin += kCall) {
        const int count = std::min(kCall, kQueries - begin);
        std::vector<TreePrediction*> outs;
        for (int j = 0; j < count; ++j) outs.push_back(&grouped[begin + j]);
        examined_grouped += forest.predictGroup(tree, img, &queries[begin], count, o, outs.data());
      }
      EXPECT_EQ(examined_grouped, examined_alone) << "N_max " << n_max << ", margin " << margin;
      std::set<int32_t> leaves;
      for (int i = 0; i < kQueries; ++i) {
        EXPECT_EQ(grouped[i].leaf, alone[i].leaf) << "query " << i << ", N_max " << n_max << ", margin " << margin;
        EXPECT_EQ(grouped[i].distance, alone[i].distance) << "query " << i;
        leaves.insert(alone[i].leaf);
      }
      if (n_max == 1) EXPECT_GT(leaves.size(), 2u) << "the queries should reach different leaves";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Seeds, Backtracking, ::testing::Values(1, 2, 3, 4, 5));

TEST(Backtracking, SecondLeafIsTheSmallestMarginBranch) {
  // Depth 2: root threshold 0.9 (left, margin 0.9), left child threshold -0.1 (right, margin 0.1).
  // Descent reaches leaf 1 (left-right); the smallest margin queued is the left child's other branch,
  // leaf 0, so N_max = 2 examines leaves 1 and 0 and never the root's right subtree.
  Tree t = fullTree(2, 9);
  t.nodes[0].threshold = 0.9f;
  t.nodes[1].threshold = -0.1f;
  t.nodes[2].threshold = 0.5f;
  Descriptor far, near;
  far.fill(0.1f);
  near.fill(0.f);
  for (int32_t l = 0; l < 4; ++l) t.setDescriptor(l, far.data());
  t.setDescriptor(0, near.data());  // leaf 0 is nearest
  t.setDescriptor(2, near.data());
  const Forest forest({t}, TrainingOptions{}, CameraModel{});
  cv::Mat img(4, 4, CV_8UC3, cv::Scalar(0, 0, 0));
  Descriptor q;
  q.fill(0.f);
  TreePrediction p;
  predictOne(forest, t, img, {1, 1, 1.f}, q.data(), 1, &p);
  EXPECT_EQ(p.leaf, 1);
  predictOne(forest, t, img, {1, 1, 1.f}, q.data(), 2, &p);
  EXPECT_EQ(p.leaf, 0);  // leaf 2 is as near but lies behind the larger margin
}

TEST(Forest, PredictRejectsBadInput) {
  const Forest forest({fullTree(2, 1)}, TrainingOptions{}, CameraModel{});
  std::vector<TreePrediction> out;
  cv::Mat img(4, 4, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_THROW(forest.predict(img, {{10, 1, 1.f}}, PredictionOptions{}, &out), std::runtime_error);
  EXPECT_THROW(forest.predict(img, {{1, 1, std::nanf("")}}, PredictionOptions{}, &out), std::runtime_error);
  EXPECT_THROW(forest.predict(cv::Mat(4, 4, CV_8UC1), {{1, 1, 1.f}}, PredictionOptions{}, &out), std::runtime_error);
  PredictionOptions zero;
  zero.max_leaves = 0;
  EXPECT_THROW(forest.predict(img, {{1, 1, 1.f}}, zero, &out), std::runtime_error);
}

TEST(TrainingOptions, ValidateNamesTheBadField) {
  TrainingOptions o;
  o.num_trees = 0;
  try {
    o.validate();
    FAIL() << "no throw";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("num_trees"), std::string::npos);
  }
}

TEST(LeafDescriptors, QuantizedDistanceMatchesTheFloatDistance) {
  // The integer distance of quantizeQuery() and Tree::setDescriptor() equals the float distance of the stored
  // values, and differs from the unquantized distance by no more than the rounding allows.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> dc(0.f, 1.f), ac(-0.15f, 0.15f);
  Tree t;
  t.leaves.resize(1);
  t.resetDescriptors();
  for (int trial = 0; trial < 200; ++trial) {
    Descriptor leaf, query;
    for (int k = 0; k < kDescriptorSize; ++k) {
      leaf[k] = isDcIndex(k) ? dc(rng) : ac(rng);
      query[k] = isDcIndex(k) ? dc(rng) : ac(rng) * 3.f;  // queries are single pixels: larger AC values
    }
    t.setDescriptor(0, leaf.data());
    QueryDescriptor q;
    quantizeQuery(query.data(), &q);
    const DescriptorDistance d = descriptorDistance(q, t.descriptor(0));
    double exact_dc = 0, exact_ac = 0, stored_ac = 0;
    for (int k = 0; k < kDescriptorSize; ++k) {
      const double e = std::pow(double(leaf[k]) - query[k], 2.0);
      (isDcIndex(k) ? exact_dc : exact_ac) += e;
      if (!isDcIndex(k)) stored_ac += std::pow(double(t.descriptorValue(0, k)) - q.v[k] / double(kAcScale), 2.0);
    }
    EXPECT_NEAR(d.ac2, stored_ac, 1e-6 * std::max(1.0, stored_ac));
    EXPECT_NEAR(d.dc2, exact_dc, 3 * 0.5 / kDcScale * 2.0 + 1e-4);
    EXPECT_NEAR(std::sqrt(d.ac2), std::sqrt(exact_ac), std::sqrt(57.0) * 0.5 / kAcScale * 2.0);
  }
  // Saturation: a leaf value beyond +-127 / kAcScale is stored as +-127.
  Descriptor big;
  big.fill(1.f);
  t.setDescriptor(0, big.data());
  EXPECT_EQ(t.descriptor(0)[1], 127);
  EXPECT_EQ(t.descriptor(0)[0], 127);  // DC 1.0 * 127
  EXPECT_EQ(t.descriptor(0)[kDescriptorSize], 0) << "the padding stays zero";
}
