#pragma once
// The backtracking loop both forests predict with (Meng et al. 2017, Algorithm 1), over any node array in the
// encoding of node_encoding.h and any feature evaluator: descend greedily, queueing the other child of every
// split node passed by |f(p) - threshold|; then restart from the queued branch of smallest margin, until
// max_leaves leaves are examined or no queued branch is within max_margin. The examined leaf of smallest
// distance wins (the first one examined on ties).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "btrf/forest/node_encoding.h"

namespace btrf {

struct BacktrackOptions {
  int max_leaves = 16;  // N_max, at least 1 (1: plain greedy descent)
  // Branches farther than this from their threshold are never queued (infinity: the paper's fixed N_max).
  float max_margin = std::numeric_limits<float>::infinity();
};

struct BacktrackResult {
  int32_t leaf = -1;     // the winner
  float distance = 0.f;  // what leaf_distance returned for it
  int examined = 0;      // leaves examined
};

struct Branch {
  float margin;  // |f(p) - threshold| at the node where the branch was left unexplored
  int32_t node;
  bool operator>(const Branch& o) const { return margin > o.margin || (margin == o.margin && node > o.node); }
};

// The unexplored branches that backtracking may still visit, ascending by (margin, node): a bounded sorted array.
// Only the `capacity` smallest can ever be popped (capacity = leaves still to examine), so larger ones are
// dropped on insertion; the pops are exactly those of a priority queue holding every branch (Algorithm 1).
class BranchQueue {
 public:
  void reset(int capacity) {
    items_.resize(static_cast<size_t>(std::max(capacity, 0)) + 1);
    head_ = size_ = 0;
    capacity_ = capacity;
  }
  bool empty() const { return head_ == size_; }
  const Branch& front() const { return items_[head_]; }
  Branch pop() {
    --capacity_;
    return items_[head_++];
  }
  void push(const Branch& b) {
    if (capacity_ <= 0) return;
    const int limit = head_ + capacity_;  // entries at or beyond this index can never be popped
    if (size_ >= limit && !(items_[limit - 1] > b)) return;
    int at = std::min(size_, limit - 1);  // the slot the last entry moves to (dropping it when full)
    while (at > head_ && items_[at - 1] > b) {
      items_[at] = items_[at - 1];
      --at;
    }
    items_[at] = b;
    size_ = std::min(size_ + 1, limit);
  }

 private:
  std::vector<Branch> items_;
  int head_ = 0;
  int size_ = 0;
  int capacity_ = 0;
};

// Backtracking of `count` queries in one tree, G of them at a time: each query's descent and restarts are exactly
// those of backtrack() below, but the G queries in flight take one step each in turn, so that the memory accesses
// of G independent descents are in flight together instead of one dependent chain at a time (the forest's node
// and image reads are cache misses far more often than arithmetic). A query that is done hands its slot to the
// next one, so G stay in flight to the end.
// nodes: the tree's node array (root at 0); feature(q, node) -> float: query q's feature value at a split node;
// leaf_distance(q, leaf) -> float: query q's distance to a leaf (not called before the leaf is reached);
// results[q] for query q.
template <int G, typename Node, typename FeatureFn, typename DistanceFn>
inline void backtrackGroup(const Node* nodes, const BacktrackOptions& options, int count, FeatureFn&& feature,
                           DistanceFn&& leaf_distance, BacktrackResult* results) {
  thread_local BranchQueue queues[G];
  int32_t at[G];
  float best[G];
  int query[G];  // the query in each slot; -1: none left for it
  int next = 0, live = 0;
  const auto take = [&](int s) {  // the next query into slot s
    if (next >= count) {
      query[s] = -1;
      return false;
    }
    query[s] = next;
    queues[s].reset(options.max_leaves - 1);
    at[s] = 0;
    best[s] = std::numeric_limits<float>::infinity();
    results[next] = BacktrackResult{};
    ++next;
    return true;
  };
  for (int s = 0; s < G; ++s) live += take(s) ? 1 : 0;
  while (live > 0) {
    for (int s = 0; s < G; ++s) {
      const int q = query[s];
      if (q < 0) continue;
      const Node& node = nodes[at[s]];
      if (!isLeafChild(node.child)) {  // TraverseTree: one step of the greedy descent, queueing the other child
        const float f = feature(q, node);
        const bool right = f > node.threshold;
        const float margin = std::fabs(f - node.threshold);
        if (margin <= options.max_margin) queues[s].push({margin, node.child + (right ? 0 : 1)});
        at[s] = node.child + (right ? 1 : 0);
        continue;
      }
      BacktrackResult& r = results[q];
      const int32_t leaf = leafIndexOfChild(node.child);
      ++r.examined;
      const float d = leaf_distance(q, leaf);
      if (r.examined == 1 || d < best[s]) {
        best[s] = d;
        r.leaf = leaf;
      }
      if (r.examined >= options.max_leaves || queues[s].empty()) {
        r.distance = best[s];
        if (!take(s)) --live;
      } else {
        at[s] = queues[s].pop().node;  // restart from the queued branch of smallest margin
      }
    }
  }
}

// One query: nodes as above; feature(node) -> float; leaf_distance(leaf) -> float.
template <typename Node, typename FeatureFn, typename DistanceFn>
inline BacktrackResult backtrack(const Node* nodes, const BacktrackOptions& options, FeatureFn&& feature,
                                 DistanceFn&& leaf_distance) {
  BacktrackResult result;
  backtrackGroup<1>(
      nodes, options, 1, [&](int, const Node& node) { return feature(node); },
      [&](int, int32_t leaf) { return leaf_distance(leaf); }, &result);
  return result;
}

}  // namespace btrf
