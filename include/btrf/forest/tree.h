#pragma once
// One regression tree in a flat layout: split nodes by index (children of node n are child and child + 1),
// leaves apart, leaf descriptors quantized to 8 bits in one contiguous, cache-line aligned array.
#include <cstddef>
#include <cstdint>
#include <new>
#include <vector>

#include <Eigen/Core>

#include "btrf/forest/features.h"
#include "btrf/forest/node_encoding.h"

namespace btrf {

struct TreeNode {
  PixelFeature feature;
  float threshold = 0.f;  // go left when f(p) <= threshold (the paper's eq. 2)
  int32_t child = -1;     // node_encoding.h: >= 0 the left child (right = child + 1); < 0 leaf -child - 1
  bool isLeaf() const { return isLeafChild(child); }
  int32_t leafIndex() const { return leafIndexOfChild(child); }
  static int32_t leafChild(int32_t leaf) { return childOfLeaf(leaf); }
};

struct TreeLeaf {
  // Predicted scene coordinate (metres): the mean of the leaf's samples, or their densest mode when
  // TrainingOptions::leaf_mode_radius_m > 0.
  Eigen::Vector3f position = Eigen::Vector3f::Zero();
  float spread = 0.f;  // sqrt of the mean squared distance to the mean, metres
  uint32_t count = 0;  // training samples that reached the leaf
};

// Leaf descriptors are stored as 8-bit integers, one 64-byte cache line per leaf (60 values and 4 zero bytes):
// value = q / scale, with scale kDcScale for the three DC values (mean intensities in [0, 1]) and kAcScale for
// the others (saturating at +-127 / kAcScale = +-0.159, beyond the 99.9th percentile of leaf means on 7-Scenes;
// the step, 0.00125, is half the median magnitude, and its rounding noise changes distances by well under 1 %).
// Query descriptors are quantized with the same scales to 16 bits (no saturation), so that the distance is an
// exact integer sum (see QueryDescriptor).
constexpr int kLeafDescriptorStride = 64;
constexpr float kDcScale = 127.f;
constexpr float kAcScale = 800.f;
inline bool isDcIndex(int k) {
  return k % kWhtPerChannel == 0;
}
inline float descriptorScale(int k) {
  return isDcIndex(k) ? kDcScale : kAcScale;
}

// A query pixel's descriptor on the leaves' integer grid; entries 60..63 are zero.
struct alignas(64) QueryDescriptor {
  int16_t v[kLeafDescriptorStride] = {};
};
void quantizeQuery(const float* values /* kDescriptorSize */, QueryDescriptor* out);

// Distances between a query and a leaf in descriptor units: the DC part (3 values) and the AC part (57 values)
// separately, so that the caller can weight the DC part.
struct DescriptorDistance {
  float dc2 = 0.f;
  float ac2 = 0.f;
  float combined(float dc_weight) const { return dc_weight * dc2 + ac2; }
};
DescriptorDistance descriptorDistance(const QueryDescriptor& q, const int8_t* leaf /* kLeafDescriptorStride */);

template <typename T, size_t kAlign>
struct AlignedAllocator {
  using value_type = T;
  template <typename U>
  struct rebind {
    using other = AlignedAllocator<U, kAlign>;
  };
  AlignedAllocator() = default;
  template <typename U>
  AlignedAllocator(const AlignedAllocator<U, kAlign>&) {}
  T* allocate(size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(kAlign))); }
  void deallocate(T* p, size_t) { ::operator delete(p, std::align_val_t(kAlign)); }
  bool operator==(const AlignedAllocator&) const { return true; }
  bool operator!=(const AlignedAllocator&) const { return false; }
};

struct Tree {
  std::vector<TreeNode> nodes;  // nodes[0] is the root
  std::vector<TreeLeaf> leaves;
  // leaves.size() * kLeafDescriptorStride: the quantized mean WHT descriptor of each leaf.
  std::vector<int8_t, AlignedAllocator<int8_t, 64>> descriptors;

  const int8_t* descriptor(int32_t leaf) const { return descriptors.data() + size_t(leaf) * kLeafDescriptorStride; }
  // Sizes the descriptor array for leaves.size() leaves, all zero.
  void resetDescriptors() { descriptors.assign(leaves.size() * kLeafDescriptorStride, 0); }
  // Quantizes kDescriptorSize values (rounded to nearest, saturated to +-127) into the leaf's slot.
  void setDescriptor(int32_t leaf, const float* values);
  // The stored value k of a leaf, back in descriptor units.
  float descriptorValue(int32_t leaf, int k) const { return descriptor(leaf)[k] / descriptorScale(k); }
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
  int maxDepth() const { return maxLeafDepth(nodes); }
};

}  // namespace btrf
