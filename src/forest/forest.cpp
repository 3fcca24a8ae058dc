#include "btrf/forest/forest.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <utility>

#include <omp.h>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

#include "btrf/error.h"
#include "btrf/forest/backtracking.h"

namespace btrf {
namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

void quantizeQuery(const float* values, QueryDescriptor* out) {
  for (int k = 0; k < kDescriptorSize; ++k) {
    // WHT values lie in [-1, 1], so |q| <= 800; the clamp (a value of +-5) keeps every difference with a leaf
    // within int16 and the sum of 64 squared differences within int32 whatever the input.
    const float x = std::clamp(values[k] * descriptorScale(k), -4000.f, 4000.f);
    out->v[k] = static_cast<int16_t>(std::lrint(x));
  }
  for (int k = kDescriptorSize; k < kLeafDescriptorStride; ++k) out->v[k] = 0;
}

void Tree::setDescriptor(int32_t leaf, const float* values) {
  int8_t* out = descriptors.data() + size_t(leaf) * kLeafDescriptorStride;
  for (int k = 0; k < kDescriptorSize; ++k)
    out[k] = static_cast<int8_t>(std::lrint(std::clamp(values[k] * descriptorScale(k), -127.f, 127.f)));
  for (int k = kDescriptorSize; k < kLeafDescriptorStride; ++k) out[k] = 0;
}

// Inlined into the backtracking loop (the public descriptorDistance() wraps it).
inline __attribute__((always_inline)) DescriptorDistance distanceInline(const QueryDescriptor& q, const int8_t* leaf) {
  int32_t all = 0;
#ifdef __SSE2__
  // 64 int8 leaf values widened to int16, differences squared and summed pairwise (pmaddwd): 4 x 16 values.
  __m128i acc = _mm_setzero_si128();
  for (int k = 0; k < kLeafDescriptorStride; k += 16) {
    const __m128i l8 = _mm_load_si128(reinterpret_cast<const __m128i*>(leaf + k));
    const __m128i sign = _mm_cmpgt_epi8(_mm_setzero_si128(), l8);
    const __m128i lo = _mm_unpacklo_epi8(l8, sign);
    const __m128i hi = _mm_unpackhi_epi8(l8, sign);
    const __m128i d_lo = _mm_sub_epi16(_mm_load_si128(reinterpret_cast<const __m128i*>(q.v + k)), lo);
    const __m128i d_hi = _mm_sub_epi16(_mm_load_si128(reinterpret_cast<const __m128i*>(q.v + k + 8)), hi);
    acc = _mm_add_epi32(acc, _mm_madd_epi16(d_lo, d_lo));
    acc = _mm_add_epi32(acc, _mm_madd_epi16(d_hi, d_hi));
  }
  acc = _mm_add_epi32(acc, _mm_shuffle_epi32(acc, _MM_SHUFFLE(1, 0, 3, 2)));
  acc = _mm_add_epi32(acc, _mm_shuffle_epi32(acc, _MM_SHUFFLE(2, 3, 0, 1)));
  all = _mm_cvtsi128_si32(acc);
#else
  for (int k = 0; k < kLeafDescriptorStride; ++k) {
    const int32_t d = int32_t(q.v[k]) - int32_t(leaf[k]);
    all += d * d;
  }
#endif
  int32_t dc = 0;
  for (int c = 0; c < 3; ++c) {
    const int32_t d = int32_t(q.v[c * kWhtPerChannel]) - int32_t(leaf[c * kWhtPerChannel]);
    dc += d * d;
  }
  DescriptorDistance r;
  r.dc2 = static_cast<float>(dc) / (kDcScale * kDcScale);
  r.ac2 = static_cast<float>(all - dc) / (kAcScale * kAcScale);
  return r;
}

DescriptorDistance descriptorDistance(const QueryDescriptor& q, const int8_t* leaf) {
  return distanceInline(q, leaf);
}

void PredictionOptions::validate() const {
  if (max_leaves < 1) throw Error("max_leaves must be at least 1");
  if (!(offset_scale > 0.f) || !std::isfinite(offset_scale)) throw Error("offset_scale must be positive");
  if (threads < 0) throw Error("threads must be >= 0");
  if (!(max_margin >= 0.f)) throw Error("max_margin must be >= 0");
  if (!(descriptor_dc_weight >= 0.f) || !std::isfinite(descriptor_dc_weight))
    throw Error("descriptor_dc_weight must be >= 0");
}

int Forest::predictTree(const Tree& tree, const cv::Mat& color, const Query& q, const PredictionOptions& options,
                        TreePrediction* out) const {
  TreePrediction* const outs[1] = {out};
  return predictGroup(tree, color, &q, 1, options, outs);
}

int Forest::predictGroup(const Tree& tree, const cv::Mat& color, const Query* queries, int count,
                         const PredictionOptions& options, TreePrediction* const* out) const {
  const float dc_weight = options.descriptor_dc_weight;
  const bool skip_empty = has_empty_leaves_;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  if (count > kPredictionChunk) throw Error("predictGroup: more than kPredictionChunk queries");
  BacktrackResult results[kPredictionChunk];
  backtrackGroup<kPredictionGroup>(
      tree.nodes.data(), {options.max_leaves, options.max_margin}, count,
      [&](int g, const TreeNode& node) {
        return evaluateFeature(color, queries[g].pixel, queries[g].inv_depth, node.feature);
      },
      [&](int g, int32_t leaf) {
        if (skip_empty && tree.leaves[leaf].count == 0) return kInf;  // an empty leaf never wins
        const QueryDescriptor* query = queries[g].descriptor;
        return query ? distanceInline(*query, tree.descriptor(leaf)).combined(dc_weight) : 0.f;
      },
      results);
  int examined = 0;
  for (int g = 0; g < count; ++g) {
    const BacktrackResult& r = results[g];
    examined += r.examined;
    TreePrediction* o = out[g];
    if (skip_empty && tree.leaves[r.leaf].count == 0) {  // every examined leaf was empty: no prediction
      o->leaf = -1;
      o->point = Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN());
      o->distance = kInf;
      continue;
    }
    o->leaf = r.leaf;
    o->point = tree.leaves[r.leaf].position;
    o->distance = std::sqrt(r.distance);
  }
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
  std::vector<QueryDescriptor> descriptors;
  if (options.max_leaves > 1) {
    descriptors.resize(n);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (long i = 0; i < static_cast<long>(n); ++i) {
      float values[kDescriptorSize];
      computeWhtDescriptor(color, pixels[i], options_.wht, values);
      quantizeQuery(values, &descriptors[i]);
    }
  }
  const double descriptor_ms = msSince(t0);

  t0 = std::chrono::steady_clock::now();
  // Pixels visited in Morton (Z-curve) order of (u, v): neighbours in the visit order probe neighbouring image
  // locations with the same node features, so the probes hit the cache far more often than in random order.
  std::vector<std::pair<uint32_t, uint32_t>> keyed(n);
  for (size_t i = 0; i < n; ++i) keyed[i] = {mortonCode(pixels[i].u, pixels[i].v), static_cast<uint32_t>(i)};
  std::sort(keyed.begin(), keyed.end());
  int64_t examined = 0;
  // Tree-major: every pixel goes through one tree before the next tree, so that one tree's nodes and leaves
  // stay in cache instead of the whole forest's.
#pragma omp parallel num_threads(threads) reduction(+ : examined)
  for (size_t t = 0; t < t_count; ++t) {
    // Chunks of kPredictionChunk neighbouring pixels (in the Morton order), kPredictionGroup in flight at a time.
    const long chunks = static_cast<long>((n + kPredictionChunk - 1) / kPredictionChunk);
#pragma omp for schedule(dynamic, 1) nowait
    for (long g = 0; g < chunks; ++g) {
      Query queries[kPredictionChunk];
      TreePrediction* outs[kPredictionChunk];
      const size_t begin = static_cast<size_t>(g) * kPredictionChunk;
      const int count = static_cast<int>(std::min<size_t>(kPredictionChunk, n - begin));
      for (int j = 0; j < count; ++j) {
        const size_t i = keyed[begin + j].second;
        const PixelSample& p = pixels[i];
        queries[j] = {p, options.offset_scale / p.depth, descriptors.empty() ? nullptr : &descriptors[i]};
        outs[j] = &(*out)[i * t_count + t];
      }
      examined += predictGroup(trees_[t], color, queries, count, options, outs);
    }
  }
  if (stats) {
    stats->descriptor_ms = descriptor_ms;
    stats->forest_ms = msSince(t0);
    stats->leaves_examined = examined;
  }
}

}  // namespace btrf
