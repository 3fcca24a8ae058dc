#pragma once
// One regression tree in a flat layout: split nodes by index (children of node n are child and child + 1),
// leaves apart, leaf descriptors in one contiguous array.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "btrf/forest/features.h"

namespace btrf {

struct TreeNode {
  PixelFeature feature;
  float threshold = 0.f;  // go left when f(p) <= threshold (the paper's eq. 2)
  int32_t child = -1;     // >= 0: index of the left child (right = child + 1); < 0: leaf index -child - 1
  bool isLeaf() const { return child < 0; }
  int32_t leafIndex() const { return -(child + 1); }  // no overflow for any child < 0 (INT32_MIN: fuzzing)
  static int32_t leafChild(int32_t leaf) { return -leaf - 1; }
};

struct TreeLeaf {
  // Predicted scene coordinate (metres): the mean of the leaf's samples, or their densest mode when
  // TrainingOptions::leaf_mode_radius_m > 0.
  Eigen::Vector3f position = Eigen::Vector3f::Zero();
  float spread = 0.f;  // sqrt of the mean squared distance to the mean, metres
  uint32_t count = 0;  // training samples that reached the leaf
};

struct Tree {
  std::vector<TreeNode> nodes;  // nodes[0] is the root
  std::vector<TreeLeaf> leaves;
  std::vector<float> descriptors;  // leaves.size() * kDescriptorSize: mean WHT descriptor of each leaf

  const float* descriptor(int32_t leaf) const { return descriptors.data() + size_t(leaf) * kDescriptorSize; }
  // Index of the leaf reached by plain greedy descent.
  int32_t descend(const cv::Mat& color, const PixelSample& p, float inv_depth) const {
    int32_t n = 0;
    while (!nodes[n].isLeaf()) {
      const TreeNode& node = nodes[n];
      n = node.child + (evaluateFeature(color, p, inv_depth, node.feature) > node.threshold ? 1 : 0);
    }
    return nodes[n].leafIndex();
  }
  // Depth (root = 0) of the deepest leaf.
  int maxDepth() const;
};

}  // namespace btrf
