// The pieces both forests share (include/btrf/forest/: node_encoding.h, tree_grower.h, backtracking.h,
// tree_codec.h; include/btrf/util/seed.h), each on mock features, evaluators and formats so that a failure
// points at the shared piece rather than at either forest.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <queue>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "btrf/error.h"
#include "btrf/forest/backtracking.h"
#include "btrf/forest/node_encoding.h"
#include "btrf/forest/tree.h"
#include "btrf/forest/tree_codec.h"
#include "btrf/forest/tree_grower.h"
#include "btrf/rgb/rgb_forest.h"
#include "btrf/util/seed.h"

using namespace btrf;

namespace {

// ---- seed.h ----

TEST(Seed, MixSeedIsSplitmix64) {
  static_assert(mixSeed(0) == 0xE220A8397B1DCDAFULL, "splitmix64's first output from state 0");
  EXPECT_EQ(mixSeed(1), 0x910A2DEC89025CC1ULL);
  EXPECT_EQ(mixSeed(kGoldenGamma), 0x6E789E6AA1B965F4ULL);  // the second output from state 0
}

// ---- node_encoding.h ----

TEST(NodeEncoding, LeafIndexRoundTripsAndNeverOverflows) {
  for (int32_t leaf : {0, 1, 7, 1 << 20, std::numeric_limits<int32_t>::max()}) {
    const int32_t child = childOfLeaf(leaf);
    EXPECT_TRUE(isLeafChild(child));
    EXPECT_EQ(leafIndexOfChild(child), leaf);
  }
  EXPECT_FALSE(isLeafChild(0));
  // INT32_MIN is no leaf a writer makes, but a corrupt file may hold it: -(child + 1) stays defined.
  static_assert(leafIndexOfChild(std::numeric_limits<int32_t>::min()) == std::numeric_limits<int32_t>::max(), "");
  // Both forests' nodes use this encoding.
  const TreeNode t{PixelFeature{}, 0.f, TreeNode::leafChild(5)};
  const RgbNode r{0, 0.f, RgbNode::leafChild(5)};
  EXPECT_EQ(t.child, r.child);
  EXPECT_EQ(t.leafIndex(), 5);
  EXPECT_EQ(r.leafIndex(), 5);
}

TEST(NodeEncoding, MaxLeafDepth) {
  // 0 -> (1, 2); 2 -> (3, 4); 4 -> (5, 6): the deepest leaves at depth 3.
  std::vector<RgbNode> nodes(7);
  nodes[0].child = 1;
  nodes[2].child = 3;
  nodes[4].child = 5;
  int32_t leaf = 0;
  for (int n : {1, 3, 5, 6}) nodes[n].child = childOfLeaf(leaf++);
  EXPECT_EQ(maxLeafDepth(nodes), 3);
  nodes.resize(1);
  nodes[0].child = childOfLeaf(0);
  EXPECT_EQ(maxLeafDepth(nodes), 0);
}

// ---- tree_grower.h ----

// Samples with one feature value each (x) and a label; the candidates are every distinct x, scored by the
// shared objectives on the labels.
class MockGrower : public TreeGrower<RgbNode> {
 public:
  MockGrower(const GrowerOptions& o, std::vector<float> x, std::vector<Eigen::Vector3f> labels)
      : TreeGrower(o), x_(std::move(x)), labels_(std::move(labels)), idx_(x_.size()) {
    for (uint32_t i = 0; i < idx_.size(); ++i) idx_[i] = i;
  }
  struct Call {
    int depth;
    SplitObjective objective;
  };
  std::vector<Call> calls;
  bool degenerate = false;  // every split sends all samples left
  const std::vector<uint32_t>& idx() const { return idx_; }

 protected:
  Split findSplit(const NodeRange& r, SplitObjective objective, bool) override {
    calls.push_back({r.depth, objective});
    Split best;
    double best_q = std::numeric_limits<double>::infinity();
    for (uint32_t i = r.begin; i < r.end; ++i) {
      const float t = x_[idx_[i]];
      LabelStats left, right;
      for (uint32_t j = r.begin; j < r.end; ++j) (x_[idx_[j]] <= t ? left : right).add(labels_[idx_[j]]);
      if (left.n < growerOptions().min_samples_leaf || right.n < growerOptions().min_samples_leaf) continue;
      const double q = objective == SplitObjective::kBalance
                           ? balanceObjective(left.n, right.n)
                           : varianceObjective(left.n, left.sum, left.sq, right.n, right.sum, right.sq);
      if (q < best_q || (q == best_q && t < best.node.threshold)) {
        best_q = q;
        best.valid = true;
        best.node.threshold = t;
      }
    }
    return best;
  }
  uint32_t partition(const NodeRange& r, const RgbNode& split) override {
    if (degenerate) return r.end;
    auto mid = std::stable_partition(idx_.begin() + r.begin, idx_.begin() + r.end,
                                     [&](uint32_t s) { return x_[s] <= split.threshold; });
    return static_cast<uint32_t>(mid - idx_.begin());
  }

 private:
  std::vector<float> x_;
  std::vector<Eigen::Vector3f> labels_;
  std::vector<uint32_t> idx_;
};

// x = 0..11; labels 0 for x < 3, 10 m away for the others: balance splits at 5, variance at 2.
MockGrower twoClusters(const GrowerOptions& o) {
  std::vector<float> x;
  std::vector<Eigen::Vector3f> labels;
  for (int i = 0; i < 12; ++i) {
    x.push_back(static_cast<float>(i));
    labels.push_back(i < 3 ? Eigen::Vector3f::Zero() : Eigen::Vector3f(10.f, 0.f, 0.f));
  }
  return MockGrower(o, x, labels);
}

TEST(TreeGrower, BalanceObjectiveSplitsAtTheMedian) {
  GrowerOptions o;
  o.max_depth = 1;
  o.balance_depth = 100;
  MockGrower g = twoClusters(o);
  const auto tree = g.grow(12);
  ASSERT_EQ(tree.nodes.size(), 3u);
  EXPECT_EQ(tree.nodes[0].threshold, 5.f);
  ASSERT_EQ(tree.leaves.size(), 2u);
  EXPECT_EQ(tree.leaves[0].size(), 6u);
  EXPECT_EQ(tree.leaves[1].size(), 6u);
}

TEST(TreeGrower, VarianceObjectiveSeparatesTheClusters) {
  GrowerOptions o;
  o.max_depth = 1;
  o.balance_depth = 0;  // UBRF: variance everywhere
  MockGrower g = twoClusters(o);
  const auto tree = g.grow(12);
  ASSERT_EQ(tree.nodes.size(), 3u);
  EXPECT_EQ(tree.nodes[0].threshold, 2.f);
  EXPECT_EQ(tree.leaves[0].size(), 3u);
  EXPECT_EQ(tree.leaves[1].size(), 9u);
}

TEST(TreeGrower, ObjectiveByDepthAndLimits) {
  GrowerOptions o;
  o.max_depth = 3;
  o.balance_depth = 1;
  o.min_samples_leaf = 2;
  MockGrower g = twoClusters(o);
  const auto tree = g.grow(12);
  ASSERT_FALSE(g.calls.empty());
  for (const auto& c : g.calls) {
    EXPECT_LT(c.depth, o.max_depth);  // nodes at max_depth are never offered for splitting
    EXPECT_EQ(c.objective, c.depth < 1 ? SplitObjective::kBalance : SplitObjective::kVariance) << c.depth;
  }
  EXPECT_TRUE(std::any_of(g.calls.begin(), g.calls.end(), [](const auto& c) { return c.depth == 2; }));
  EXPECT_LE(maxLeafDepth(tree.nodes), o.max_depth);
  // The leaves partition the samples, in breadth-first order of their nodes, each with at least 2 samples.
  uint32_t covered = 0;
  for (size_t l = 0; l < tree.leaves.size(); ++l) {
    EXPECT_GE(tree.leaves[l].size(), 2u);
    covered += tree.leaves[l].size();
    EXPECT_EQ(tree.nodes[tree.leaves[l].node].leafIndex(), static_cast<int32_t>(l));
    if (l > 0) EXPECT_LT(tree.leaves[l - 1].node, tree.leaves[l].node);
  }
  EXPECT_EQ(covered, 12u);
  for (size_t n = 0; n < tree.nodes.size(); ++n)
    if (!tree.nodes[n].isLeaf()) EXPECT_GT(tree.nodes[n].child, static_cast<int32_t>(n));
}

TEST(TreeGrower, OneSidedPartitionMakesALeaf) {
  GrowerOptions o;
  MockGrower g = twoClusters(o);
  g.degenerate = true;
  const auto tree = g.grow(12);
  ASSERT_EQ(tree.nodes.size(), 1u);
  EXPECT_TRUE(tree.nodes[0].isLeaf());
  ASSERT_EQ(tree.leaves.size(), 1u);
  EXPECT_EQ(tree.leaves[0].size(), 12u);
}

TEST(TreeGrower, LevelCallbackPerLevel) {
  GrowerOptions o;
  o.max_depth = 2;
  MockGrower g = twoClusters(o);
  std::vector<int> depths;
  const auto tree = g.grow(12, [&](int depth, int64_t nodes) {
    depths.push_back(depth);
    EXPECT_GT(nodes, 0);
  });
  EXPECT_EQ(depths, (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(tree.nodes.size(), 7u);
}

// ---- backtracking.h ----

// A random tree over descriptor dimensions (RgbNode), a random query and a distance per leaf.
struct MockTree {
  std::vector<RgbNode> nodes;
  std::vector<float> leaf_distance;
};

MockTree randomTree(std::mt19937_64& rng, int splits, int dims) {
  MockTree t;
  t.nodes.resize(1);
  std::vector<int32_t> open{0};
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  for (int s = 0; s < splits && !open.empty(); ++s) {
    const size_t pick = std::uniform_int_distribution<size_t>(0, open.size() - 1)(rng);
    const int32_t n = open[pick];
    open.erase(open.begin() + static_cast<long>(pick));
    t.nodes[n].dim = static_cast<uint16_t>(std::uniform_int_distribution<int>(0, dims - 1)(rng));
    t.nodes[n].threshold = unit(rng);
    t.nodes[n].child = static_cast<int32_t>(t.nodes.size());
    open.push_back(t.nodes[n].child);
    open.push_back(t.nodes[n].child + 1);
    t.nodes.resize(t.nodes.size() + 2);
  }
  int32_t leaf = 0;
  for (int32_t n : open) t.nodes[n].child = childOfLeaf(leaf++);
  for (int32_t l = 0; l < leaf; ++l) t.leaf_distance.push_back(unit(rng));
  return t;
}

struct Traced {
  BacktrackResult result;
  std::vector<int32_t> visited;
};

Traced run(const MockTree& t, const std::vector<float>& q, BacktrackOptions o) {
  Traced tr;
  tr.result = backtrack(
      t.nodes.data(), o, [&](const RgbNode& n) { return q[n.dim]; },
      [&](int32_t leaf) {
        tr.visited.push_back(leaf);
        return t.leaf_distance[leaf];
      });
  return tr;
}

int32_t descend(const MockTree& t, const std::vector<float>& q, int32_t n = 0) {
  while (!t.nodes[n].isLeaf()) n = t.nodes[n].child + (q[t.nodes[n].dim] > t.nodes[n].threshold ? 1 : 0);
  return t.nodes[n].leafIndex();
}

class BacktrackLoop : public ::testing::TestWithParam<int> {
 protected:
  void SetUp() override {
    rng_.seed(mixSeed(static_cast<uint64_t>(GetParam())));
    tree_ = randomTree(rng_, 40, 4);
    std::uniform_real_distribution<float> unit(0.f, 1.f);
    for (float& v : query_) v = unit(rng_);
  }
  std::mt19937_64 rng_;
  MockTree tree_;
  std::vector<float> query_ = std::vector<float>(4);
};

TEST_P(BacktrackLoop, OneLeafIsPlainDescent) {
  const Traced t = run(tree_, query_, {1, std::numeric_limits<float>::infinity()});
  EXPECT_EQ(t.result.examined, 1);
  EXPECT_EQ(t.result.leaf, descend(tree_, query_));
  EXPECT_EQ(t.result.distance, tree_.leaf_distance[t.result.leaf]);
}

TEST_P(BacktrackLoop, AllLeavesIsBruteForce) {
  const int leaves = static_cast<int>(tree_.leaf_distance.size());
  const Traced t = run(tree_, query_, {leaves + 3, std::numeric_limits<float>::infinity()});
  EXPECT_EQ(t.result.examined, leaves);
  std::vector<int32_t> sorted = t.visited;
  std::sort(sorted.begin(), sorted.end());
  for (int32_t l = 0; l < leaves; ++l) EXPECT_EQ(sorted[l], l);  // every leaf exactly once
  const auto nearest = std::min_element(tree_.leaf_distance.begin(), tree_.leaf_distance.end());
  EXPECT_EQ(t.result.leaf, nearest - tree_.leaf_distance.begin());
  EXPECT_EQ(t.result.distance, *nearest);
}

TEST_P(BacktrackLoop, SecondLeafComesFromTheSmallestMargin) {
  const Traced t = run(tree_, query_, {2, std::numeric_limits<float>::infinity()});
  ASSERT_EQ(t.result.examined, 2);
  // The greedy path's other children, by margin: the second examined leaf is the greedy leaf below the nearest.
  float best_margin = std::numeric_limits<float>::infinity();
  int32_t branch = -1;
  for (int32_t n = 0; !tree_.nodes[n].isLeaf();) {
    const RgbNode& node = tree_.nodes[n];
    const bool right = query_[node.dim] > node.threshold;
    const float margin = std::fabs(query_[node.dim] - node.threshold);
    if (margin < best_margin) {
      best_margin = margin;
      branch = node.child + (right ? 0 : 1);
    }
    n = node.child + (right ? 1 : 0);
  }
  EXPECT_EQ(t.visited[0], descend(tree_, query_));
  EXPECT_EQ(t.visited[1], descend(tree_, query_, branch));
  // A margin bound below that margin stops after the first leaf.
  EXPECT_EQ(run(tree_, query_, {2, best_margin * 0.5f}).result.examined, 1);
}

INSTANTIATE_TEST_SUITE_P(Seeds, BacktrackLoop, ::testing::Range(1, 9));

TEST(BranchQueue, PopsAsAnUnboundedPriorityQueue) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> margin(0.f, 4.f);
  for (int capacity : {1, 3, 10}) {
    BranchQueue bounded;
    bounded.reset(capacity);
    std::priority_queue<Branch, std::vector<Branch>, std::greater<Branch>> all;
    int32_t node = 0;
    for (int popped = 0; popped < capacity;) {
      for (int k = 0; k < 5; ++k) {
        const Branch b{std::round(margin(rng)), node++};  // rounded: ties broken by node
        bounded.push(b);
        all.push(b);
      }
      ASSERT_FALSE(bounded.empty());
      const Branch got = bounded.pop();
      EXPECT_EQ(got.node, all.top().node) << capacity;
      EXPECT_EQ(got.margin, all.top().margin);
      all.pop();
      ++popped;
    }
  }
}

// ---- tree_codec.h ----

struct MockCodecTree {
  std::vector<RgbNode> nodes;
  std::vector<RgbLeaf> leaves;
  std::vector<uint8_t> payload;  // one byte per leaf
};

struct MockFormat {
  using Tree = MockCodecTree;
  size_t nodeBytes() const { return 4 + 4; }
  size_t descriptorBytes() const { return 1; }
  void writeSplit(ByteWriter& w, const RgbNode& n) const { w.put<float>(n.threshold); }
  void readSplit(ByteReader& r, RgbNode* n) const { n->threshold = r.getFinite(); }
  void checkSplit(const ByteReader& r, const RgbNode& n) const {
    if (!n.isLeaf() && n.threshold > 100.f) r.fail("threshold out of range");
  }
  void writeDescriptors(ByteWriter& w, const Tree& t) const { w.putBytes(t.payload.data(), t.payload.size()); }
  void readDescriptors(ByteReader& r, Tree* t) const {
    t->payload.resize(t->leaves.size());
    r.getBytes(t->payload.data(), t->payload.size());
  }
};

MockCodecTree codecTree() {
  MockCodecTree t;
  t.nodes.resize(3);
  t.nodes[0] = {0, 0.5f, 1};
  t.nodes[1].child = childOfLeaf(1);
  t.nodes[2].child = childOfLeaf(0);
  for (int l = 0; l < 2; ++l) {
    RgbLeaf leaf;
    leaf.position = Eigen::Vector3f(1.f + l, 2.f, 3.f);
    leaf.spread = 0.25f * l;
    leaf.count = 10u + l;
    t.leaves.push_back(leaf);
    t.payload.push_back(static_cast<uint8_t>(200 + l));
  }
  return t;
}

std::vector<MockCodecTree> decode(const std::vector<uint8_t>& bytes) {
  ByteReader r(bytes.data(), bytes.size(), "mock", "model");
  return readTreesToEnd(r, MockFormat{});
}

std::string decodeError(const std::vector<uint8_t>& bytes) {
  try {
    decode(bytes);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::vector<uint8_t> encode(const std::vector<MockCodecTree>& trees) {
  ByteWriter w;
  writeTrees(w, trees, MockFormat{});
  return w.bytes;
}

TEST(TreeCodec, RoundTrip) {
  const std::vector<MockCodecTree> trees{codecTree(), codecTree()};
  const std::vector<uint8_t> bytes = encode(trees);
  // count, then per tree: 2 counts, 3 nodes, 2 leaves, 2 descriptor bytes
  EXPECT_EQ(bytes.size(), 4u + 2 * (8 + 3 * 8 + 2 * (kLeafRecordBytes + 1)));
  const std::vector<MockCodecTree> back = decode(bytes);
  ASSERT_EQ(back.size(), 2u);
  for (const MockCodecTree& t : back) {
    ASSERT_EQ(t.nodes.size(), 3u);
    for (size_t n = 0; n < 3; ++n) {
      EXPECT_EQ(t.nodes[n].child, trees[0].nodes[n].child);
      EXPECT_EQ(t.nodes[n].threshold, trees[0].nodes[n].threshold);
    }
    ASSERT_EQ(t.leaves.size(), 2u);
    EXPECT_EQ(t.leaves[1].position, trees[0].leaves[1].position);
    EXPECT_EQ(t.leaves[1].spread, 0.25f);
    EXPECT_EQ(t.leaves[1].count, 11u);
    EXPECT_EQ(t.payload, trees[0].payload);
  }
  EXPECT_EQ(encode(back), bytes);
}

TEST(TreeCodec, RejectsBadReferencesCountsAndTrailingBytes) {
  auto with = [](auto edit) {
    MockCodecTree t = codecTree();
    edit(t);
    return decodeError(encode({t}));
  };
  EXPECT_NE(with([](MockCodecTree& t) { t.nodes[0].child = 0; }).find("child index out of range"), std::string::npos);
  EXPECT_NE(with([](MockCodecTree& t) { t.nodes[0].child = 2; }).find("child index out of range"), std::string::npos);
  EXPECT_NE(with([](MockCodecTree& t) { t.nodes[2].child = childOfLeaf(1); }).find("bad leaf reference"),
            std::string::npos);
  EXPECT_NE(
      with([](MockCodecTree& t) { t.nodes[2].child = std::numeric_limits<int32_t>::min(); }).find("bad leaf reference"),
      std::string::npos);
  EXPECT_NE(with([](MockCodecTree& t) {
              t.leaves.push_back(t.leaves[0]);
              t.payload.push_back(0);
            }).find("leaf not referenced"),
            std::string::npos);
  EXPECT_NE(with([](MockCodecTree& t) { t.nodes[0].threshold = 1000.f; }).find("threshold out of range"),
            std::string::npos);
  std::vector<uint8_t> bytes = encode({codecTree()});
  bytes.push_back(0);
  EXPECT_NE(decodeError(bytes).find("trailing bytes"), std::string::npos);
  bytes = encode({codecTree()});
  bytes[4] = 0xff;  // node count far beyond the file
  EXPECT_NE(decodeError(bytes).find("exceed the file size"), std::string::npos);
  bytes = encode({});
  EXPECT_NE(decodeError(bytes).find("tree count out of range"), std::string::npos);
}

}  // namespace
