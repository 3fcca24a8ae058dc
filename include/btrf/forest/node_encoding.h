#pragma once
// The node encoding both forests share (ranger's flat layout, src/Tree.h): the nodes of a tree in one array,
// the root first; a split node's children are `child` (left) and `child + 1` (right), both after it; a leaf
// node stores its leaf index l as child = -l - 1. A node type (TreeNode, RgbNode) has an int32_t `child` and
// a float `threshold` (go left when the feature value is <= threshold) besides its own feature.
#include <algorithm>
#include <cstdint>
#include <vector>

namespace btrf {

constexpr bool isLeafChild(int32_t child) {
  return child < 0;
}
// -(child + 1), not -child - 1: that overflows for child = INT32_MIN (fuzzing found it in both model readers).
constexpr int32_t leafIndexOfChild(int32_t child) {
  return -(child + 1);
}
constexpr int32_t childOfLeaf(int32_t leaf) {
  return -leaf - 1;
}

// Depth (root = 0) of the deepest leaf of a node array in this encoding (children after their parent).
template <typename Node>
int maxLeafDepth(const std::vector<Node>& nodes) {
  std::vector<int> depth(nodes.size(), 0);
  int deepest = 0;
  for (size_t n = 0; n < nodes.size(); ++n) {
    if (isLeafChild(nodes[n].child)) {
      deepest = std::max(deepest, depth[n]);
      continue;
    }
    depth[nodes[n].child] = depth[nodes[n].child + 1] = depth[n] + 1;
  }
  return deepest;
}

}  // namespace btrf
