// Training of the RGB-only forest: the sample-balance objective |L - R| / (L + R) at depth < L_max (the
// median of a candidate dimension balances exactly; among the candidates, the dimension whose values spread
// most wins ties, as in a kd-tree), the spatial-variance objective sum_d |S_d| / |S| V(S_d) below it (every
// split position of every candidate dimension, on the sorted values). Nodes in breadth-first order, one
// in-place partitioned index array, one std::mt19937_64 per tree derived from the master seed.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>

#include <omp.h>

#include "btrf/error.h"
#include "btrf/forest/tree_grower.h"
#include "btrf/rgb/rgb_forest.h"
#include "btrf/util/seed.h"

namespace btrf {
namespace {

GrowerOptions toGrowerOptions(const RgbTrainingOptions& o) {
  GrowerOptions g;
  g.max_depth = o.max_depth;
  g.min_samples_leaf = o.min_samples_leaf;
  g.balance_depth = o.balance_depth;
  g.threads = 1;  // one tree per thread instead; nodes in breadth-first order draw from one generator
  return g;
}

// The RGB forest on the grower: a split thresholds one dimension of the projected descriptor; leaves keep the
// mean scene coordinate and the mean descriptor re-normalised to unit length.
class TreeBuilder : public TreeGrower<RgbNode> {
 public:
  TreeBuilder(const std::vector<float>& desc, const std::vector<Eigen::Vector3f>& world, int dims,
              const RgbTrainingOptions& o, uint64_t seed)
      : TreeGrower(toGrowerOptions(o)), desc_(desc), world_(world), dims_(dims), o_(o), rng_(seed) {}

  RgbTree build(std::vector<uint32_t> idx) {
    idx_ = std::move(idx);
    Grown grown = grow(static_cast<uint32_t>(idx_.size()));
    RgbTree tree;
    tree.nodes = std::move(grown.nodes);
    for (const NodeRange& leaf : grown.leaves) makeLeaf(leaf, &tree);
    return tree;
  }

 protected:
  Split findSplit(const NodeRange& w, SplitObjective objective, bool) override {
    const std::vector<int> dims = candidateDims();
    if (objective == SplitObjective::kBalance) return balanceSplit(w, dims);
    if (spread2(w) < o_.min_spread_m * o_.min_spread_m) return {};
    return varianceSplit(w, dims);
  }
  // Partitions [begin, end) by x[dim] <= threshold; returns the first index of the right side.
  uint32_t partition(const NodeRange& w, const RgbNode& split) override {
    return static_cast<uint32_t>(std::partition(idx_.begin() + w.begin, idx_.begin() + w.end,
                                                [&](uint32_t s) { return value(s, split.dim) <= split.threshold; }) -
                                 idx_.begin());
  }

 private:
  float value(uint32_t sample, int dim) const { return desc_[static_cast<size_t>(sample) * dims_ + dim]; }

  double spread2(const NodeRange& w) const {
    LabelStats st;
    for (size_t i = w.begin; i < w.end; ++i) st.add(world_[idx_[i]]);
    return st.variance();
  }

  std::vector<int> candidateDims() {
    std::vector<int> all(dims_);
    std::iota(all.begin(), all.end(), 0);
    const int k = std::min(o_.num_features, dims_);
    for (int i = 0; i < k; ++i) {
      std::uniform_int_distribution<int> pick(i, dims_ - 1);
      std::swap(all[i], all[pick(rng_)]);
    }
    all.resize(k);
    return all;
  }

  static Split makeSplit(int dim, float threshold) {
    Split s;
    s.valid = dim >= 0;
    s.node.dim = static_cast<uint16_t>(std::max(dim, 0));
    s.node.threshold = threshold;
    return s;
  }
  // The balance objective (|L - R| / (L + R)) of the threshold at the median of dimension d, with the median's
  // ties on the side that balances better; q > 1 when a side would have fewer than min_samples_leaf.
  std::pair<double, float> medianThreshold(const NodeRange& w, int d, std::vector<float>* values) const;
  Split balanceSplit(const NodeRange& w, const std::vector<int>& dims) const;
  Split varianceSplit(const NodeRange& w, const std::vector<int>& dims) const;
  void makeLeaf(const NodeRange& w, RgbTree* tree) const;

  const std::vector<float>& desc_;
  const std::vector<Eigen::Vector3f>& world_;
  int dims_;
  const RgbTrainingOptions& o_;
  std::mt19937_64 rng_;
  std::vector<uint32_t> idx_;
};

std::pair<double, float> TreeBuilder::medianThreshold(const NodeRange& w, int d, std::vector<float>* values) const {
  const size_t n = w.size();
  std::nth_element(values->begin(), values->begin() + n / 2, values->end());
  const float median = (*values)[n / 2];
  // Left: values <= threshold. The median itself may sit in a run of ties: pick the side that balances.
  size_t left = 0, equal = 0;
  for (size_t i = 0; i < n; ++i) {
    const float v = value(idx_[w.begin + i], d);
    left += v < median;
    equal += v == median;
  }
  float t = median;
  size_t l = left + equal;
  if (left > 0 && std::llabs(static_cast<long long>(2 * left) - static_cast<long long>(n)) <
                      std::llabs(static_cast<long long>(2 * l) - static_cast<long long>(n))) {
    // Put the ties on the right: the threshold just below the median.
    t = std::nextafter(median, -std::numeric_limits<float>::infinity());
    l = left;
  }
  const size_t min_leaf = static_cast<size_t>(o_.min_samples_leaf);
  if (l < min_leaf || n - l < min_leaf) return {2.0, t};
  return {balanceObjective(static_cast<int64_t>(l), static_cast<int64_t>(n - l)), t};
}

// Among the candidate dimensions, the best balance wins; within 1e-3 of it, the dimension whose values spread
// most (as in a kd-tree).
TreeBuilder::Split TreeBuilder::balanceSplit(const NodeRange& w, const std::vector<int>& dims) const {
  const size_t n = w.size();
  std::vector<float> values(n);
  double best_q = 2.0, best_var = -1.0;
  int best_dim = -1;
  float best_t = 0.f;
  for (int d : dims) {
    double s = 0.0, s2 = 0.0;
    for (size_t i = 0; i < n; ++i) {
      values[i] = value(idx_[w.begin + i], d);
      s += values[i];
      s2 += static_cast<double>(values[i]) * values[i];
    }
    const double var = s2 / n - (s / n) * (s / n);
    const auto [q, t] = medianThreshold(w, d, &values);
    if (q > 1.0) continue;
    const bool better = q < best_q - 1e-3 || (std::fabs(q - best_q) <= 1e-3 && var > best_var);
    if (better) {
      best_q = q;
      best_var = var;
      best_dim = d;
      best_t = t;
    }
  }
  return makeSplit(best_dim, best_t);
}

// Every split position of every candidate dimension, on the sorted values, by prefix sums of the labels.
TreeBuilder::Split TreeBuilder::varianceSplit(const NodeRange& w, const std::vector<int>& dims) const {
  const size_t n = w.size();
  const size_t min_leaf = static_cast<size_t>(o_.min_samples_leaf);
  std::vector<std::pair<float, uint32_t>> sorted(n);
  double best_q = std::numeric_limits<double>::infinity();
  int best_dim = -1;
  float best_t = 0.f;
  std::vector<Eigen::Vector3d> prefix(n + 1);
  std::vector<double> prefix_sq(n + 1);
  for (int d : dims) {
    for (size_t i = 0; i < n; ++i) sorted[i] = {value(idx_[w.begin + i], d), idx_[w.begin + i]};
    std::sort(sorted.begin(), sorted.end());
    prefix[0].setZero();
    prefix_sq[0] = 0.0;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = world_[sorted[i].second].cast<double>();
      prefix[i + 1] = prefix[i] + p;
      prefix_sq[i + 1] = prefix_sq[i] + p.squaredNorm();
    }
    for (size_t k = min_leaf; k + min_leaf <= n; ++k) {
      if (!(sorted[k - 1].first < sorted[k].first)) continue;
      const double nl = static_cast<double>(k), nr = static_cast<double>(n - k);
      const Eigen::Vector3d rs = prefix[n] - prefix[k];
      const double sse_l = prefix_sq[k] - prefix[k].squaredNorm() / nl;
      const double sse_r = (prefix_sq[n] - prefix_sq[k]) - rs.squaredNorm() / nr;
      const double q = (sse_l + sse_r) / static_cast<double>(n);  // sum_d |S_d| / |S| V(S_d)
      if (q < best_q) {
        best_q = q;
        best_dim = d;
        best_t = 0.5f * (sorted[k - 1].first + sorted[k].first);
        if (!(best_t > sorted[k - 1].first)) best_t = sorted[k - 1].first;  // float midpoint rounding
      }
    }
  }
  return makeSplit(best_dim, best_t);
}

void TreeBuilder::makeLeaf(const NodeRange& w, RgbTree* tree) const {
  const size_t n = w.size();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<double> d(dims_, 0.0);
  for (size_t i = w.begin; i < w.end; ++i) {
    mean += world_[idx_[i]].cast<double>();
    for (int k = 0; k < dims_; ++k) d[k] += value(idx_[i], k);
  }
  mean /= static_cast<double>(n);
  double sq = 0.0;
  for (size_t i = w.begin; i < w.end; ++i) sq += (world_[idx_[i]].cast<double>() - mean).squaredNorm();
  RgbLeaf l;
  l.position = mean.cast<float>();
  l.spread = static_cast<float>(std::sqrt(sq / n));
  l.count = static_cast<uint32_t>(n);
  tree->leaves.push_back(l);
  double norm = 0.0;
  for (double v : d) norm += v * v;
  norm = norm > 0.0 ? std::sqrt(norm) : 1.0;
  for (int k = 0; k < dims_; ++k) {
    const long q = std::lround(d[k] / norm * kLeafDescriptorScale);
    tree->descriptors.push_back(static_cast<int8_t>(std::clamp<long>(q, -127, 127)));
  }
}

}  // namespace

RgbForest trainRgbForest(const RgbSampleSet& samples, const CameraModel& camera, const RgbTrainingOptions& options,
                         RgbTrainingSummary* summary) {
  options.validate();
  camera.validate();
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = samples.world.size();
  if (samples.root_sift.rows != static_cast<int>(n) || (n > 0 && samples.root_sift.cols != kSiftSize))
    throw Error("RGB training: descriptors and scene coordinates differ in number");
  if (n < 2 * static_cast<size_t>(options.min_samples_leaf) || n < 8)
    throw Error("RGB training: too few samples (" + std::to_string(n) + "); are there keypoints with valid depth?");
  if (n > std::numeric_limits<uint32_t>::max()) throw Error("RGB training: too many samples");

  // PCA on at most 100000 evenly strided samples (deterministic).
  DescriptorProjection projection;
  if (options.descriptor_dims < kSiftSize) {
    const size_t step = std::max<size_t>(1, n / 100000);
    cv::Mat subset;
    for (size_t i = 0; i < n; i += step) subset.push_back(samples.root_sift.row(static_cast<int>(i)));
    projection = learnPcaProjection(subset, options.descriptor_dims);
  }
  const std::vector<float> desc = projection.projectAll(samples.root_sift);
  const int dims = projection.dims();

  std::vector<RgbTree> trees(options.num_trees);
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int t = 0; t < options.num_trees; ++t) {
    const uint64_t seed = mixSeed(options.seed * 0x100000001B3ULL + static_cast<uint64_t>(t) + 1);
    std::mt19937_64 rng(seed);
    std::vector<uint32_t> idx(n);
    std::iota(idx.begin(), idx.end(), 0u);
    if (options.max_samples_per_tree > 0 && static_cast<size_t>(options.max_samples_per_tree) < n) {
      const size_t k = static_cast<size_t>(options.max_samples_per_tree);
      for (size_t i = 0; i < k; ++i) {
        std::uniform_int_distribution<size_t> pick(i, n - 1);
        std::swap(idx[i], idx[pick(rng)]);
      }
      idx.resize(k);
    }
    TreeBuilder builder(desc, samples.world, dims, options, rng());
    trees[t] = builder.build(std::move(idx));
  }
  if (summary) {
    *summary = RgbTrainingSummary{};
    for (const RgbTree& t : trees) {
      summary->nodes += static_cast<int64_t>(t.nodes.size());
      summary->leaves += static_cast<int64_t>(t.leaves.size());
      int64_t count = 0;
      for (const RgbLeaf& l : t.leaves) count += l.count;
      summary->samples += count;
      summary->max_depth = std::max(summary->max_depth, maxLeafDepth(t.nodes));
    }
    summary->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  RgbForest forest(std::move(trees), options, camera, std::move(projection));
  if (!options.point_map) return forest;
  RgbPointMap map;
  map.dims = dims;
  map.positions = samples.world;
  map.descriptors.resize(n * static_cast<size_t>(dims));
  for (size_t i = 0; i < n * static_cast<size_t>(dims); ++i) {
    const long q = std::lround(desc[i] * kLeafDescriptorScale);
    map.descriptors[i] = static_cast<int8_t>(std::clamp<long>(q, -127, 127));
  }
  forest.setPointMap(std::move(map));
  return forest;
}

}  // namespace btrf
