#pragma once
// Preemptive RANSAC (Nister 2005) in the scheme of Shotton et al. 2013: K hypotheses from minimal samples,
// scored on successive batches of data, the worse half dropped each round, survivors refit on the inliers
// seen so far; the winner is refined on all its inliers. One driver for every estimator.
//
// Estimator concept:
//   using Model = ...;
//   static constexpr int kSampleSize;                       // correspondences per minimal sample
//   size_t numSampleable() const;                           // correspondences minimal samples draw from
//   size_t numData() const;                                 // data items hypotheses are scored on
//   bool solveMinimal(const size_t* sample, Model* model) const;  // false: degenerate sample
//   bool isInlier(const Model& model, size_t data) const;
//   bool refit(const std::vector<size_t>& inlier_data, Model* model) const;  // false: keep the model
// Optional, for speed (the same test as isInlier, up to float rounding):
//   struct Batch;  void makeBatch(const size_t* data, size_t count, Batch*) const;
//   void batchInliers(const Model&, const Batch&, std::vector<size_t>* inliers) const;  // appends inlier data
//   struct RefitState;  // the moments of a hypothesis's inliers so far: each round adds only the new ones
//   bool refitIncremental(const size_t* new_inliers, size_t count, RefitState*, Model*) const;  // false: keep
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <numeric>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include <omp.h>

#include "btrf/error.h"

namespace btrf {

// Loops over fewer data-hypothesis pairs than this run on one thread: a parallel region costs a barrier,
// and barriers are what slows down most when other processes compete for the cores.
constexpr size_t kMinParallelWork = 32768;

template <typename E, typename = void>
struct HasBatchScoring : std::false_type {};
template <typename E>
struct HasBatchScoring<E, std::void_t<typename E::Batch>> : std::true_type {};
struct NoStateHolder {
  struct RefitState {};
};
template <typename E, typename = void>
struct HasIncrementalRefit : std::false_type {};
template <typename E>
struct HasIncrementalRefit<E, std::void_t<typename E::RefitState>> : std::true_type {};

struct PreemptiveRansacOptions {
  int num_hypotheses = 1024;     // K
  int batch_size = 500;          // data items added to the score each round
  int max_attempts_factor = 20;  // at most K * factor minimal samples are drawn
  int refine_iterations = 5;     // final refinement: re-collect inliers on all data and refit
  uint64_t seed = 42;
  int threads = 0;  // 0: all; the result does not depend on it
  void validate() const {
    if (num_hypotheses < 1) throw Error("num_hypotheses must be >= 1");
    if (batch_size < 1) throw Error("batch_size must be >= 1");
    if (max_attempts_factor < 1) throw Error("max_attempts_factor must be >= 1");
    if (refine_iterations < 0) throw Error("refine_iterations must be >= 0");
    if (threads < 0) throw Error("threads must be >= 0");
  }
};

template <typename Model>
struct PreemptiveRansacResult {
  bool success = false;
  std::string failure_reason;
  Model model{};
  std::vector<size_t> inliers;  // data indices, after the final refinement
  int hypotheses = 0;           // valid hypotheses generated
  int sample_attempts = 0;
  int rounds = 0;
  double hypothesis_ms = 0.0;  // generation + preemptive rounds
  double refine_ms = 0.0;      // final refinement
};

// Final refinement: collects the inliers of *model on all data and refits, until the inlier set stops changing
// or after `iterations` refits. Returns the inliers of the final model.
template <typename Estimator>
std::vector<size_t> refineOnInliers(const Estimator& est, int iterations, int threads,
                                    typename Estimator::Model* model) {
  const size_t n_data = est.numData();
  std::vector<size_t> all;
  for (int it = 0; it <= iterations; ++it) {
    std::vector<char> in(n_data, 0);
#pragma omp parallel for schedule(static) num_threads(threads) if (n_data >= kMinParallelWork)
    for (long i = 0; i < static_cast<long>(n_data); ++i) in[i] = est.isInlier(*model, static_cast<size_t>(i));
    std::vector<size_t> now;
    for (size_t i = 0; i < n_data; ++i)
      if (in[i]) now.push_back(i);
    const bool stable = now == all;
    all.swap(now);
    if (stable || it == iterations) break;
    if (!est.refit(all, model)) break;
  }
  return all;
}

namespace ransac_detail {

// Minimal samples drawn sequentially from *rng (deterministic), solved in parallel in chunks, until
// num_hypotheses are valid or num_hypotheses * max_attempts_factor samples were tried.
template <typename Estimator>
std::vector<typename Estimator::Model> generateHypotheses(const Estimator& est, const PreemptiveRansacOptions& options,
                                                          int threads, std::mt19937_64* rng, long* attempts) {
  using Model = typename Estimator::Model;
  std::uniform_int_distribution<size_t> pick(0, est.numSampleable() - 1);
  std::vector<Model> hyps;
  const long max_attempts = static_cast<long>(options.num_hypotheses) * options.max_attempts_factor;
  *attempts = 0;
  while (static_cast<int>(hyps.size()) < options.num_hypotheses && *attempts < max_attempts) {
    const long chunk =
        std::min<long>(options.num_hypotheses - static_cast<long>(hyps.size()), max_attempts - *attempts);
    std::vector<size_t> samples(static_cast<size_t>(chunk) * Estimator::kSampleSize);
    for (size_t& s : samples) s = pick(*rng);
    std::vector<Model> models(chunk);
    std::vector<char> ok(chunk, 0);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (long k = 0; k < chunk; ++k) ok[k] = est.solveMinimal(samples.data() + k * Estimator::kSampleSize, &models[k]);
    for (long k = 0; k < chunk; ++k)
      if (ok[k]) hyps.push_back(models[k]);
    *attempts += chunk;
  }
  return hyps;
}

// One preemptive round: the data order[pos, end) scored against every active hypothesis, their inliers
// collected (batched when the estimator offers it).
template <typename Estimator>
void scoreRound(const Estimator& est, const std::vector<typename Estimator::Model>& hyps,
                const std::vector<int>& active, const size_t* order, size_t count, int threads, std::vector<int>* score,
                std::vector<std::vector<size_t>>* inliers) {
  const bool parallel_scoring = active.size() * count >= kMinParallelWork;
  if constexpr (HasBatchScoring<Estimator>::value) {
    typename Estimator::Batch batch;
    est.makeBatch(order, count, &batch);
#pragma omp parallel for schedule(dynamic, 4) num_threads(threads) if (parallel_scoring)
    for (long a = 0; a < static_cast<long>(active.size()); ++a) {
      const int h = active[a];
      const size_t before = (*inliers)[h].size();
      est.batchInliers(hyps[h], batch, &(*inliers)[h]);
      (*score)[h] += static_cast<int>((*inliers)[h].size() - before);
    }
  } else {
#pragma omp parallel for schedule(dynamic, 4) num_threads(threads) if (parallel_scoring)
    for (long a = 0; a < static_cast<long>(active.size()); ++a) {
      const int h = active[a];
      for (size_t i = 0; i < count; ++i) {
        if (est.isInlier(hyps[h], order[i])) {
          ++(*score)[h];
          (*inliers)[h].push_back(order[i]);
        }
      }
    }
  }
}

// Preemption: batches of the shuffled data scored, the better half kept and refitted on its inliers, until one
// hypothesis is left or the data are exhausted (then the best score wins). Returns the winner's index.
template <typename Estimator>
int preempt(const Estimator& est, const PreemptiveRansacOptions& options, int threads, std::mt19937_64* rng,
            std::vector<typename Estimator::Model>* hyps, int* rounds) {
  const size_t n_data = est.numData();
  std::vector<size_t> order(n_data);
  std::iota(order.begin(), order.end(), size_t{0});
  std::shuffle(order.begin(), order.end(), *rng);
  std::vector<int> score(hyps->size(), 0);
  std::vector<std::vector<size_t>> inliers(hyps->size());
  using RefitState = typename std::conditional_t<HasIncrementalRefit<Estimator>::value, Estimator, NoStateHolder>::RefitState;
  std::vector<RefitState> states(HasIncrementalRefit<Estimator>::value ? hyps->size() : 0);
  std::vector<int> active(hyps->size());
  std::iota(active.begin(), active.end(), 0);
  const auto better = [&](int a, int b) { return score[a] > score[b]; };
  size_t pos = 0;
  while (active.size() > 1 && pos < n_data) {
    const size_t end = std::min(n_data, pos + static_cast<size_t>(options.batch_size));
    scoreRound(est, *hyps, active, order.data() + pos, end - pos, threads, &score, &inliers);
    pos = end;
    ++*rounds;
    std::stable_sort(active.begin(), active.end(), better);
    active.resize((active.size() + 1) / 2);
    if constexpr (HasIncrementalRefit<Estimator>::value) {
      // Each hypothesis's new inliers join its moments; the inlier lists are emptied (the scores stay).
#pragma omp parallel for schedule(dynamic, 4) num_threads(threads) if (active.size() >= 8)
      for (long a = 0; a < static_cast<long>(active.size()); ++a) {
        std::vector<size_t>& in = inliers[active[a]];
        est.refitIncremental(in.data(), in.size(), &states[active[a]], &(*hyps)[active[a]]);
        in.clear();
      }
    } else {
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (active.size() >= 8)
      for (long a = 0; a < static_cast<long>(active.size()); ++a) est.refit(inliers[active[a]], &(*hyps)[active[a]]);
    }
  }
  if (active.size() > 1) std::stable_sort(active.begin(), active.end(), better);  // data exhausted
  return active.front();
}

}  // namespace ransac_detail

template <typename Estimator>
PreemptiveRansacResult<typename Estimator::Model> preemptiveRansac(const Estimator& est,
                                                                   const PreemptiveRansacOptions& options) {
  using Model = typename Estimator::Model;
  options.validate();
  PreemptiveRansacResult<Model> result;
  const auto t0 = std::chrono::steady_clock::now();
  auto ms = [](std::chrono::steady_clock::time_point a) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count();
  };
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  if (est.numSampleable() < static_cast<size_t>(Estimator::kSampleSize) || est.numData() == 0) {
    result.failure_reason = "too few correspondences for a minimal sample";
    return result;
  }
  std::mt19937_64 rng(options.seed);
  long attempts = 0;
  std::vector<Model> hyps = ransac_detail::generateHypotheses(est, options, threads, &rng, &attempts);
  result.sample_attempts = static_cast<int>(attempts);
  result.hypotheses = static_cast<int>(hyps.size());
  if (hyps.empty()) {
    result.failure_reason = "no valid hypothesis: every minimal sample was degenerate or not rigid";
    result.hypothesis_ms = ms(t0);
    return result;
  }
  result.model = hyps[ransac_detail::preempt(est, options, threads, &rng, &hyps, &result.rounds)];
  result.hypothesis_ms = ms(t0);
  const auto t1 = std::chrono::steady_clock::now();
  result.inliers = refineOnInliers(est, options.refine_iterations, threads, &result.model);
  result.refine_ms = ms(t1);
  result.success = true;
  return result;
}

}  // namespace btrf
