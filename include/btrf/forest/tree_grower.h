#pragma once
// One level-by-level tree grower for both forests (ranger's Tree::grow() over splitNodeInternal(), src/Tree.cpp).
// Every node owns a [begin, end) range of one sample array that the forest partitions in place; the nodes of one
// level are split one after the other, or in parallel when there are at least 2 x threads of them. Nodes come in
// breadth-first order (children of node n at child, child + 1, node_encoding.h) and leaves are numbered in that
// order. What differs between the forests sits behind two hooks: findSplit (the feature type, how a sample's
// feature value is computed, the candidates and their scoring under the node's objective) and partition; the
// forest then makes its leaf payload from the leaves' ranges.
#include <algorithm>
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "btrf/forest/node_encoding.h"

namespace btrf {

// The split objectives of Meng et al. 2017, sec. III-B, both minimised.
enum class SplitObjective {
  kBalance,   // |L - R| / (L + R): balanced trees, so that backtracking finds the nearest leaves
  kVariance,  // sum_d |S_d| / |S| V(S_d): the spatial variance of the scene-coordinate labels
};

// The objectives on label sums (sum = sum of labels, sq = sum of squared norms of labels of one side).
double balanceObjective(int64_t left, int64_t right);
double varianceObjective(int64_t left, const Eigen::Vector3d& left_sum, double left_sq, int64_t right,
                         const Eigen::Vector3d& right_sum, double right_sq);

// Label statistics of a set of samples: count, sum and sum of squared norms of their scene coordinates.
struct LabelStats {
  int64_t n = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double sq = 0.0;
  void add(const Eigen::Vector3f& m) {
    ++n;
    sum += m.cast<double>();
    sq += m.cast<double>().squaredNorm();
  }
  void add(const LabelStats& o) {
    n += o.n;
    sum += o.sum;
    sq += o.sq;
  }
  // V(S): the mean squared distance to the mean (0 for no sample).
  double variance() const { return n > 0 ? std::max(0.0, sq / n - (sum / n).squaredNorm()) : 0.0; }
};

struct GrowerOptions {
  int max_depth = 25;        // nodes at this depth (root: 0) become leaves
  int min_samples_leaf = 1;  // nodes with fewer than twice this become leaves; findSplit keeps it on each side
  // The objective schedule: nodes at depth < balance_depth (L_max) split by SplitObjective::kBalance, deeper ones
  // by kVariance (both forests' behaviour; 0: kVariance everywhere, the paper's UBRF).
  int balance_depth = 8;
  int threads = 1;  // nodes of a level in parallel (OpenMP) when there are at least 2 x threads of them
  SplitObjective objectiveAt(int depth) const {
    return depth < balance_depth ? SplitObjective::kBalance : SplitObjective::kVariance;
  }
};

// A node being grown: its slot in the node array and its samples [begin, end).
struct NodeRange {
  int32_t node = 0;
  uint32_t begin = 0;
  uint32_t end = 0;
  int depth = 0;
  uint32_t size() const { return end - begin; }
};

// Node: TreeNode, RgbNode or any type with the encoding of node_encoding.h.
template <typename Node>
class TreeGrower {
 public:
  struct Split {
    bool valid = false;  // false: the node becomes a leaf
    Node node{};         // the split's feature and threshold; the grower sets child
  };
  struct Grown {
    std::vector<Node> nodes;        // nodes[0] is the root
    std::vector<NodeRange> leaves;  // leaves[l]: the samples of leaf l
  };
  using LevelCallback = std::function<void(int depth, int64_t nodes)>;  // after each level

  explicit TreeGrower(const GrowerOptions& options) : options_(options) {}
  virtual ~TreeGrower() = default;

  // Grows a tree over samples [0, num_samples), calling findSplit for every node that may split and partition
  // for every split found. A split whose partition leaves one side empty makes a leaf.
  Grown grow(uint32_t num_samples, const LevelCallback& on_level = {});

 protected:
  // The best split of the range's samples under the objective, or !valid. parallel_inside: the nodes of this
  // level run one after the other, so the hook may use the threads itself. Called concurrently for the nodes
  // of a level otherwise: it may only read the samples, and write nothing but its result.
  virtual Split findSplit(const NodeRange& range, SplitObjective objective, bool parallel_inside) = 0;
  // Reorders the range's samples, those going left (feature value <= split.threshold) first; returns the first
  // index of the right side. Called concurrently for disjoint ranges like findSplit.
  virtual uint32_t partition(const NodeRange& range, const Node& split) = 0;
  const GrowerOptions& growerOptions() const { return options_; }

 private:
  std::vector<NodeRange> splitLevel(const std::vector<NodeRange>& level, Grown* tree);

  GrowerOptions options_;
};

template <typename Node>
typename TreeGrower<Node>::Grown TreeGrower<Node>::grow(uint32_t num_samples, const LevelCallback& on_level) {
  Grown tree;
  tree.nodes.emplace_back();
  std::vector<NodeRange> level{{0, 0, num_samples, 0}};
  while (!level.empty()) {
    std::vector<NodeRange> next = splitLevel(level, &tree);
    if (on_level) on_level(level.front().depth, static_cast<int64_t>(tree.nodes.size()));
    level.swap(next);
  }
  return tree;
}

template <typename Node>
std::vector<NodeRange> TreeGrower<Node>::splitLevel(const std::vector<NodeRange>& level, Grown* tree) {
  const long count = static_cast<long>(level.size());
  const int threads = std::max(options_.threads, 1);
  const bool by_node = count >= 2L * threads;
  const uint32_t min_split = 2u * static_cast<uint32_t>(std::max(options_.min_samples_leaf, 1));
  std::vector<Split> splits(level.size());
  std::vector<uint32_t> mids(level.size(), 0);
#pragma omp parallel for schedule(dynamic) num_threads(threads) if (by_node && threads > 1)
  for (long k = 0; k < count; ++k) {
    const NodeRange& r = level[k];
    if (r.depth >= options_.max_depth || r.size() < min_split) continue;
    splits[k] = findSplit(r, options_.objectiveAt(r.depth), !by_node);
    if (splits[k].valid) mids[k] = partition(r, splits[k].node);
  }
  std::vector<NodeRange> next;
  for (long k = 0; k < count; ++k) {
    const NodeRange& r = level[k];
    if (!splits[k].valid || mids[k] <= r.begin || mids[k] >= r.end) {
      tree->nodes[r.node].child = childOfLeaf(static_cast<int32_t>(tree->leaves.size()));
      tree->leaves.push_back(r);
      continue;
    }
    const int32_t child = static_cast<int32_t>(tree->nodes.size());
    tree->nodes[r.node] = splits[k].node;
    tree->nodes[r.node].child = child;
    // emplace_back may reallocate: no reference into nodes may live across it (ASan: heap-use-after-free).
    tree->nodes.emplace_back();
    tree->nodes.emplace_back();
    next.push_back({child, r.begin, mids[k], r.depth + 1});
    next.push_back({child + 1, mids[k], r.end, r.depth + 1});
  }
  return next;
}

}  // namespace btrf
