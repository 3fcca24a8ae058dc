#include "btrf/forest/forest.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <queue>

#include <omp.h>

#include "btrf/error.h"

namespace btrf {
namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Squared L2 distance; the first (DC, mean intensity) value of each channel is weighted by dc_weight.
float squaredDistance(const float* a, const float* b, float dc_weight) {
  float s = 0.f;
  for (int c = 0; c < 3; ++c) {
    const float* x = a + c * kWhtPerChannel;
    const float* y = b + c * kWhtPerChannel;
    const float dc = x[0] - y[0];
    s += dc_weight * dc * dc;
    for (int i = 1; i < kWhtPerChannel; ++i) {
      const float d = x[i] - y[i];
      s += d * d;
    }
  }
  return s;
}

struct Branch {
  float margin;  // |f(p) - threshold| at the node where the branch was left unexplored
  int32_t node;
  bool operator>(const Branch& o) const { return margin > o.margin || (margin == o.margin && node > o.node); }
};

}  // namespace

void PredictionOptions::validate() const {
  if (max_leaves < 1) throw Error("max_leaves must be at least 1");
  if (!(offset_scale > 0.f) || !std::isfinite(offset_scale)) throw Error("offset_scale must be positive");
  if (threads < 0) throw Error("threads must be >= 0");
  if (!(max_margin >= 0.f)) throw Error("max_margin must be >= 0");
  if (!(descriptor_dc_weight >= 0.f) || !std::isfinite(descriptor_dc_weight))
    throw Error("descriptor_dc_weight must be >= 0");
}

int Tree::maxDepth() const {
  if (nodes.empty()) return 0;
  std::vector<int> depth(nodes.size(), 0);
  int deepest = 0;
  for (size_t n = 0; n < nodes.size(); ++n) {
    if (nodes[n].isLeaf()) {
      deepest = std::max(deepest, depth[n]);
      continue;
    }
    depth[nodes[n].child] = depth[nodes[n].child + 1] = depth[n] + 1;
  }
  return deepest;
}

int Forest::predictTree(const Tree& tree, const cv::Mat& color, const Query& q, const PredictionOptions& options,
                        TreePrediction* out) const {
  const PixelSample& p = q.pixel;
  const float inv_depth = q.inv_depth;
  const float* query = q.descriptor;
  const int max_leaves = options.max_leaves;
  // Min-heap of unexplored branches. A small reused buffer: at most depth * max_leaves entries.
  thread_local std::vector<Branch> heap;
  heap.clear();
  const auto cmp = std::greater<Branch>();
  float best = std::numeric_limits<float>::infinity();
  int examined = 0;
  int32_t start = 0;
  while (true) {
    int32_t n = start;
    while (!tree.nodes[n].isLeaf()) {  // TraverseTree: greedy descent, queueing the other child
      const TreeNode& node = tree.nodes[n];
      const float f = evaluateFeature(color, p, inv_depth, node.feature);
      const bool right = f > node.threshold;
      if (max_leaves > 1) {
        heap.push_back({std::fabs(f - node.threshold), node.child + (right ? 0 : 1)});
        std::push_heap(heap.begin(), heap.end(), cmp);
      }
      n = node.child + (right ? 1 : 0);
    }
    const int32_t leaf = tree.nodes[n].leafIndex();
    ++examined;
    const float d = query ? squaredDistance(tree.descriptor(leaf), query, options.descriptor_dc_weight) : 0.f;
    if (examined == 1 || d < best) {
      best = d;
      out->leaf = leaf;
    }
    if (examined >= max_leaves || heap.empty() || heap.front().margin > options.max_margin) break;
    std::pop_heap(heap.begin(), heap.end(), cmp);
    start = heap.back().node;
    heap.pop_back();
  }
  out->point = tree.leaves[out->leaf].position;
  out->distance = std::sqrt(best);
  return examined;
}

void Forest::predict(const cv::Mat& color, const std::vector<PixelSample>& pixels, const PredictionOptions& options,
                     std::vector<TreePrediction>* out, PredictionStats* stats) const {
  options.validate();
  if (trees_.empty()) throw Error("the forest has no trees");
  if (color.empty() || color.type() != CV_8UC3) throw Error("prediction needs an 8-bit BGR colour image");
  for (const PixelSample& p : pixels) {
    if (p.u >= color.cols || p.v >= color.rows || !(p.depth > 0.f) || !std::isfinite(p.depth))
      throw Error("query pixel outside the image or without valid depth");
  }
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  const size_t n = pixels.size();
  const size_t t_count = trees_.size();
  out->assign(n * t_count, TreePrediction{});

  auto t0 = std::chrono::steady_clock::now();
  std::vector<float> descriptors;
  if (options.max_leaves > 1) {
    descriptors.resize(n * kDescriptorSize);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (long i = 0; i < static_cast<long>(n); ++i)
      computeWhtDescriptor(color, pixels[i], options_.wht, descriptors.data() + i * kDescriptorSize);
  }
  const double descriptor_ms = msSince(t0);

  t0 = std::chrono::steady_clock::now();
  int64_t examined = 0;
#pragma omp parallel for schedule(dynamic, 64) num_threads(threads) reduction(+ : examined)
  for (long i = 0; i < static_cast<long>(n); ++i) {
    const PixelSample& p = pixels[i];
    const float inv_depth = options.offset_scale / p.depth;
    const float* query = descriptors.empty() ? nullptr : descriptors.data() + i * kDescriptorSize;
    for (size_t t = 0; t < t_count; ++t)
      examined += predictTree(trees_[t], color, {p, inv_depth, query}, options, &(*out)[i * t_count + t]);
  }
  if (stats) {
    stats->descriptor_ms = descriptor_ms;
    stats->forest_ms = msSince(t0);
    stats->leaves_examined = examined;
  }
}

}  // namespace btrf
