#include "btrf/forest/trainer.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>

#include <omp.h>

#include "btrf/error.h"
#include "btrf/forest/leaf_statistics.h"
#include "btrf/forest/tree_grower.h"
#include "btrf/forest/view_augmentation.h"
#include "btrf/geometry/depth.h"

namespace btrf {
namespace {

struct Sample {
  uint32_t frame = 0;
  PixelSample pixel;
  Eigen::Vector3f label = Eigen::Vector3f::Zero();
};

struct Candidate {
  PixelFeature feature;
  std::vector<uint32_t> threshold_positions;
};

GrowerOptions toGrowerOptions(const TrainingOptions& o, int threads) {
  GrowerOptions g;
  g.max_depth = o.max_depth;
  g.min_samples_leaf = o.min_samples_leaf;
  g.balance_depth = o.balance_depth;
  g.threads = threads;
  return g;
}

// The RGB-D forest on the grower: pixel-comparison features of a sample's frame, candidate thresholds drawn from
// the node's feature values, leaves with the scene-coordinate mode and the mean WHT descriptor.
class TreeTrainer : public TreeGrower<TreeNode> {
 public:
  TreeTrainer(const std::vector<RgbdFrame>& frames, const TrainingOptions& options, uint64_t seed, int threads)
      : TreeGrower(toGrowerOptions(options, threads)),
        frames_(frames),
        options_(options),
        seed_(seed),
        threads_(threads) {}

  Tree train(const std::function<void(int, int64_t, const std::string&)>& on_level);
  int64_t sampleCount() const { return static_cast<int64_t>(samples_.size()); }

 protected:
  Split findSplit(const NodeRange& task, SplitObjective objective, bool parallel_candidates) override;
  uint32_t partition(const NodeRange& task, const TreeNode& split) override;

 private:
  void drawSamples();
  float feature(const Sample& s, const PixelFeature& f) const {
    return evaluateFeature(frames_[s.frame].color, s.pixel, 1.f / s.pixel.depth, f);
  }
  std::vector<Candidate> drawCandidates(const NodeRange& task) const;
  struct Scored {
    double objective = std::numeric_limits<double>::infinity();
    Split split;
  };
  void scoreCandidate(const NodeRange& task, SplitObjective objective, const Candidate& c, const int16_t* values,
                      Scored* best) const;
  void makeLeaves(Tree* tree, const std::vector<NodeRange>& leaf_tasks) const;

  const std::vector<RgbdFrame>& frames_;
  const TrainingOptions& options_;
  uint64_t seed_;
  int threads_;
  std::vector<Sample> samples_;
};

void TreeTrainer::drawSamples() {
  std::mt19937_64 rng(mixSeed(seed_ ^ 0x5a5a5a5aULL));
  std::vector<uint32_t> order(frames_.size());
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  const size_t used = std::min<size_t>(order.size(), static_cast<size_t>(options_.frames_per_tree));
  order.resize(used);
  std::sort(order.begin(), order.end());
  std::vector<uint64_t> frame_seeds(used);
  for (auto& s : frame_seeds) s = rng();

  std::vector<std::vector<Sample>> per_frame(used);
#pragma omp parallel for schedule(dynamic) num_threads(threads_)
  for (long k = 0; k < static_cast<long>(used); ++k) {
    std::mt19937_64 frng(frame_seeds[k]);
    std::vector<LabelledPixel> pixels;
    pixels.reserve(options_.pixels_per_frame);
    const RgbdFrame& f = frames_[order[k]];
    sampleLabelledPixels(f, f.world_from_camera, options_.pixels_per_frame, &frng, &pixels);
    auto& out = per_frame[k];
    out.reserve(pixels.size());
    for (const LabelledPixel& p : pixels) out.push_back({order[k], p.pixel, p.label});
  }
  for (auto& v : per_frame) samples_.insert(samples_.end(), v.begin(), v.end());
}

void TreeTrainer::scoreCandidate(const NodeRange& task, SplitObjective objective, const Candidate& c,
                                 const int16_t* values, Scored* best) const {
  // values[i - task.begin]: the candidate's feature (an integer in [-255, 255]) for sample i.
  std::vector<float> thresholds;
  thresholds.reserve(c.threshold_positions.size());
  for (uint32_t pos : c.threshold_positions) thresholds.push_back(values[pos - task.begin]);
  std::sort(thresholds.begin(), thresholds.end());
  thresholds.erase(std::unique(thresholds.begin(), thresholds.end()), thresholds.end());
  // bins[k]: samples with thresholds[k-1] < f <= thresholds[k]; the last bin holds f > every threshold.
  // bin_of[f + 255] = k: the bin of every possible feature value, looked up instead of searched.
  std::array<uint8_t, 511> bin_of;
  for (int f = -255, k = 0; f <= 255; ++f) {
    while (k < static_cast<int>(thresholds.size()) && thresholds[k] < static_cast<float>(f)) ++k;
    bin_of[f + 255] = static_cast<uint8_t>(k);
  }
  const bool balance = objective == SplitObjective::kBalance;
  std::vector<LabelStats> bins(thresholds.size() + 1);
  if (balance) {  // the balance objective needs the counts only
    for (uint32_t i = task.begin; i < task.end; ++i) ++bins[bin_of[values[i - task.begin] + 255]].n;
  } else {
    for (uint32_t i = task.begin; i < task.end; ++i) bins[bin_of[values[i - task.begin] + 255]].add(samples_[i].label);
  }
  LabelStats total;
  for (const LabelStats& b : bins) total.add(b);
  LabelStats left;
  for (size_t k = 0; k < thresholds.size(); ++k) {
    left.add(bins[k]);
    const int64_t nr = total.n - left.n;
    if (left.n < options_.min_samples_leaf || nr < options_.min_samples_leaf) continue;
    const double q = balance
                         ? balanceObjective(left.n, nr)
                         : varianceObjective(left.n, left.sum, left.sq, nr, total.sum - left.sum, total.sq - left.sq);
    if (q < best->objective) {
      best->objective = q;
      best->split.valid = true;
      best->split.node.feature = c.feature;
      best->split.node.threshold = thresholds[k];
    }
  }
}

std::vector<Candidate> TreeTrainer::drawCandidates(const NodeRange& task) const {
  std::mt19937_64 rng(mixSeed(seed_ + kGoldenGamma * (static_cast<uint64_t>(task.node) + 1)));
  std::uniform_real_distribution<float> offset(-options_.max_offset_pm, options_.max_offset_pm);
  std::uniform_int_distribution<int> channel(0, 2);
  std::uniform_int_distribution<uint32_t> position(task.begin, task.end - 1);
  std::vector<Candidate> candidates(options_.num_features);
  for (Candidate& c : candidates) {
    c.feature.dx = offset(rng);
    c.feature.dy = offset(rng);
    c.feature.c1 = static_cast<uint8_t>(channel(rng));
    c.feature.c2 = static_cast<uint8_t>(channel(rng));
    c.threshold_positions.resize(options_.num_thresholds);
    for (uint32_t& p : c.threshold_positions) p = position(rng);
  }
  return candidates;
}

TreeTrainer::Split TreeTrainer::findSplit(const NodeRange& task, SplitObjective objective, bool parallel_candidates) {
  const uint32_t n = task.size();
  LabelStats all;
  for (uint32_t i = task.begin; i < task.end; ++i) all.add(samples_[i].label);
  if (std::sqrt(all.variance()) < options_.min_spread_m) return {};
  const std::vector<Candidate> candidates = drawCandidates(task);
  // Every candidate's feature for every sample, computed sample by sample: the candidates' probes of one sample
  // lie around it and hit the same cache lines, instead of one pass over every image per candidate. Stored
  // candidate-major (values[k * n + i]) for the scoring passes.
  const size_t num_candidates = candidates.size();
  std::vector<int16_t> values(num_candidates * n);
#pragma omp parallel for schedule(static) num_threads(threads_) if (parallel_candidates)
  for (long i = 0; i < static_cast<long>(n); ++i) {
    const Sample& s = samples_[task.begin + i];
    const cv::Mat& color = frames_[s.frame].color;
    const float inv_depth = 1.f / s.pixel.depth;
    for (size_t k = 0; k < num_candidates; ++k)
      values[k * n + i] = static_cast<int16_t>(evaluateFeature(color, s.pixel, inv_depth, candidates[k].feature));
  }
  std::vector<Scored> best(num_candidates);
#pragma omp parallel for schedule(dynamic) num_threads(threads_) if (parallel_candidates)
  for (long k = 0; k < static_cast<long>(num_candidates); ++k)
    scoreCandidate(task, objective, candidates[k], values.data() + k * n, &best[k]);

  Scored winner;
  for (const Scored& s : best)
    if (s.split.valid && s.objective < winner.objective) winner = s;  // first best wins: deterministic
  return winner.split;
}

uint32_t TreeTrainer::partition(const NodeRange& task, const TreeNode& split) {
  // Stable: samples stay sorted by frame inside every node, which keeps feature lookups cache-friendly.
  auto mid = std::stable_partition(samples_.begin() + task.begin, samples_.begin() + task.end,
                                   [&](const Sample& s) { return feature(s, split.feature) <= split.threshold; });
  return static_cast<uint32_t>(mid - samples_.begin());
}

void TreeTrainer::makeLeaves(Tree* tree, const std::vector<NodeRange>& leaf_tasks) const {
  tree->leaves.resize(leaf_tasks.size());
  tree->resetDescriptors();
#pragma omp parallel for schedule(dynamic, 16) num_threads(threads_)
  for (long l = 0; l < static_cast<long>(leaf_tasks.size()); ++l) {
    const NodeRange& t = leaf_tasks[l];
    std::vector<double> desc(kDescriptorSize, 0.0);
    float d[kDescriptorSize];
    for (uint32_t i = t.begin; i < t.end; ++i) {
      const Sample& s = samples_[i];
      computeWhtDescriptor(frames_[s.frame].color, s.pixel, options_.wht, d);
      for (int k = 0; k < kDescriptorSize; ++k) desc[k] += d[k];
    }
    TreeLeaf& leaf = tree->leaves[l];
    setLeafPosition(
        t.size(), [&](uint32_t i) -> const Eigen::Vector3f& { return samples_[t.begin + i].label; },
        options_.leaf_mode_radius_m, &leaf);
    const int64_t n = leaf.count;
    float mean[kDescriptorSize];
    for (int k = 0; k < kDescriptorSize; ++k) mean[k] = static_cast<float>(desc[k] / std::max<int64_t>(n, 1));
    tree->setDescriptor(static_cast<int32_t>(l), mean);
  }
}

Tree TreeTrainer::train(const std::function<void(int, int64_t, const std::string&)>& on_level) {
  drawSamples();
  on_level(0, 0, "sampling");
  if (samples_.size() < 1) throw Error("no training pixel with valid depth");
  Grown grown =
      grow(static_cast<uint32_t>(samples_.size()), [&](int depth, int64_t nodes) { on_level(depth, nodes, "level"); });
  Tree tree;
  tree.nodes = std::move(grown.nodes);
  makeLeaves(&tree, grown.leaves);
  on_level(tree.maxDepth(), static_cast<int64_t>(tree.nodes.size()), "leaves");
  return tree;
}

}  // namespace

void TrainingOptions::validate() const {
  auto check = [](bool ok, const char* what) {
    if (!ok) throw Error(std::string("invalid training option: ") + what);
  };
  check(num_trees >= 1 && num_trees <= 64, "num_trees must be in [1, 64]");
  check(frames_per_tree >= 1, "frames_per_tree must be >= 1");
  check(pixels_per_frame >= 1 && pixels_per_frame <= 1000000, "pixels_per_frame must be in [1, 1e6]");
  check(max_depth >= 0 && max_depth <= 40, "max_depth must be in [0, 40]");
  check(balance_depth >= 0, "balance_depth (L_max) must be >= 0");
  check(num_features >= 1 && num_features <= 10000, "num_features must be in [1, 10000]");
  check(num_thresholds >= 1 && num_thresholds <= 1000, "num_thresholds must be in [1, 1000]");
  check(min_samples_leaf >= 1, "min_samples_leaf must be >= 1");
  check(std::isfinite(min_spread_m) && min_spread_m >= 0.0, "min_spread_m must be >= 0");
  check(std::isfinite(max_offset_pm) && max_offset_pm >= 0.f, "max_offset_pm must be >= 0");
  check(std::isfinite(leaf_mode_radius_m) && leaf_mode_radius_m >= 0.0, "leaf_mode_radius_m must be >= 0");
  check(threads >= 0, "threads must be >= 0");
  wht.validate();
  augmentation.validate();
}

Forest trainForest(const std::vector<RgbdFrame>& frames, const TrainingOptions& options,
                   const ProgressCallback& progress, TrainingSummary* summary) {
  options.validate();
  if (frames.empty()) throw Error("no training frames");
  for (const RgbdFrame& f : frames) {
    f.validate();
    if (f.depth.empty()) throw Error("training frame " + f.name + " has no depth");
    if (!f.has_pose) throw Error("training frame " + f.name + " has no ground-truth pose");
    if (!(f.camera == frames.front().camera)) throw Error("training frame " + f.name + " has another camera");
  }
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<RgbdFrame> augmented;
  if (options.augmentation.views > 0) augmented = withRotatedViews(frames, options.augmentation, options.seed);
  const std::vector<RgbdFrame>& used = options.augmentation.views > 0 ? augmented : frames;
  auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  std::vector<Tree> trees;
  TrainingSummary sum;
  for (int t = 0; t < options.num_trees; ++t) {
    TreeTrainer trainer(used, options, mixSeed(options.seed * 1000003ULL + static_cast<uint64_t>(t)), threads);
    trees.push_back(trainer.train([&](int depth, int64_t nodes, const std::string& stage) {
      if (progress) progress({t, options.num_trees, depth, nodes, trainer.sampleCount(), seconds(), stage});
    }));
    sum.samples += trainer.sampleCount();
    sum.nodes += static_cast<int64_t>(trees.back().nodes.size());
    sum.leaves += static_cast<int64_t>(trees.back().leaves.size());
    sum.max_depth = std::max(sum.max_depth, trees.back().maxDepth());
  }
  sum.seconds = seconds();
  if (summary) *summary = sum;
  if (progress)
    progress({options.num_trees, options.num_trees, sum.max_depth, sum.nodes, sum.samples, sum.seconds, "done"});
  return Forest(std::move(trees), options, frames.front().camera);
}

}  // namespace btrf
