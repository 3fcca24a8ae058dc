#include "btrf/ransac/kabsch_estimator.h"

#include <cmath>
#include <limits>

#include "btrf/error.h"
#include "btrf/ransac/kabsch.h"

namespace btrf {

void KabschEstimatorOptions::validate() const {
  if (!(inlier_threshold_m > 0.0) || !std::isfinite(inlier_threshold_m))
    throw Error("inlier_threshold_m must be positive");
  if (!(rigidity_tolerance_m > 0.0)) throw Error("rigidity_tolerance_m must be positive");
  if (!(min_sample_spread_m >= 0.0)) throw Error("min_sample_spread_m must be >= 0");
}

KabschEstimator::KabschEstimator(const std::vector<Eigen::Vector3f>& camera_points,
                                 const std::vector<Eigen::Vector3f>& world_points, int per_pixel,
                                 const KabschEstimatorOptions& options)
    : camera_(camera_points), world_(world_points), per_pixel_(per_pixel), options_(options) {
  options_.validate();
  if (per_pixel < 1 || world_points.size() != camera_points.size() * static_cast<size_t>(per_pixel))
    throw Error("KabschEstimator: world_points must hold per_pixel predictions for every camera point");
  threshold2_ = static_cast<float>(options_.inlier_threshold_m * options_.inlier_threshold_m);
}

bool KabschEstimator::solveMinimal(const size_t* sample, Model* model) const {
  Eigen::Matrix3Xd c(3, 3), w(3, 3);
  for (int k = 0; k < 3; ++k) {
    c.col(k) = camera_[sample[k] / per_pixel_].cast<double>();
    w.col(k) = world_[sample[k]].cast<double>();
  }
  for (int a = 0; a < 3; ++a) {
    for (int b = a + 1; b < 3; ++b) {
      const double dc = (c.col(a) - c.col(b)).norm();
      if (dc < options_.min_sample_spread_m) return false;  // also rejects the same pixel twice
      if (std::fabs(dc - (w.col(a) - w.col(b)).norm()) > options_.rigidity_tolerance_m) return false;
    }
  }
  return solveKabsch(c, w, model) == 1;
}

float KabschEstimator::residual2(const Model& model, size_t i, int* which) const {
  const Eigen::Matrix3f r = model.linear().cast<float>();
  const Eigen::Vector3f t = model.translation().cast<float>();
  const Eigen::Vector3f p = r * camera_[i] + t;
  float best = std::numeric_limits<float>::infinity();
  const Eigen::Vector3f* w = world_.data() + i * per_pixel_;
  for (int k = 0; k < per_pixel_; ++k) {
    const float d = (p - w[k]).squaredNorm();
    if (d < best) {
      best = d;
      if (which) *which = k;
    }
  }
  return best;
}

void KabschEstimator::makeBatch(const size_t* data, size_t count, Batch* b) const {
  b->data.assign(data, data + count);
  b->camera.resize(3 * count);
  b->world.resize(3 * count * per_pixel_);
  for (size_t j = 0; j < count; ++j) {
    const Eigen::Vector3f& c = camera_[data[j]];
    for (int a = 0; a < 3; ++a) b->camera[a * count + j] = c[a];
    const Eigen::Vector3f* w = world_.data() + data[j] * per_pixel_;
    for (int k = 0; k < per_pixel_; ++k)
      for (int a = 0; a < 3; ++a) b->world[(k * 3 + a) * count + j] = w[k][a];
  }
}

// ThreadSanitizer instruments the resolver of target_clones (a call of __tsan_func_entry), and the dynamic loader
// runs that resolver while it relocates libbtrf_core.so, before the TSan runtime is initialised: every TSan
// binary then died with SIGSEGV before main. TSan builds keep the baseline version only.
#if defined(__SANITIZE_THREAD__)
#define BTRF_THREAD_SANITIZER 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define BTRF_THREAD_SANITIZER 1
#endif
#endif
// And only on x86: "avx2" names no target on aarch64 (or any other architecture), where GCC rejects it.
#if defined(BTRF_THREAD_SANITIZER) || !(defined(__x86_64__) || defined(__i386__))
#define BTRF_AVX2_CLONES
#else
#define BTRF_AVX2_CLONES __attribute__((target_clones("avx2", "default")))
#endif

namespace {

// The hot loop of preemptive RANSAC: nearest prediction of each transformed camera point, for a batch.
// Compiled for AVX2 as well as the baseline; the loader picks what the CPU has.
BTRF_AVX2_CLONES void nearestSquaredDistances(const float* rt, const float* camera,
                                                                               const float* world, size_t n,
                                                                               int per_pixel, float* best, float* px,
                                                                               float* py, float* pz) {
  for (size_t j = 0; j < n; ++j) {
    const float x = camera[j], y = camera[n + j], z = camera[2 * n + j];
    px[j] = rt[0] * x + rt[1] * y + rt[2] * z + rt[3];
    py[j] = rt[4] * x + rt[5] * y + rt[6] * z + rt[7];
    pz[j] = rt[8] * x + rt[9] * y + rt[10] * z + rt[11];
    best[j] = std::numeric_limits<float>::infinity();
  }
  for (int k = 0; k < per_pixel; ++k) {
    const float* wx = world + (k * 3) * n;
    const float* wy = wx + n;
    const float* wz = wy + n;
    for (size_t j = 0; j < n; ++j) {
      const float dx = px[j] - wx[j], dy = py[j] - wy[j], dz = pz[j] - wz[j];
      const float d = dx * dx + dy * dy + dz * dz;
      best[j] = d < best[j] ? d : best[j];
    }
  }
}

// Index of the prediction nearest p among w[0, n) (the first of equals): the one a refit pairs p with.
int nearestPrediction(const Eigen::Vector3f& p, const Eigen::Vector3f* w, int n) {
  int which = 0;
  float best = (p - w[0]).squaredNorm();
  for (int c = 1; c < n; ++c) {
    const float d = (p - w[c]).squaredNorm();
    if (d < best) {
      best = d;
      which = c;
    }
  }
  return which;
}

}  // namespace

void KabschEstimator::batchInliers(const Model& model, const Batch& b, std::vector<size_t>* inliers) const {
  const size_t n = b.data.size();
  thread_local std::vector<float> buffer;
  buffer.resize(4 * n);
  float rt[12];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rt[r * 4 + c] = static_cast<float>(model.linear()(r, c));
    rt[r * 4 + 3] = static_cast<float>(model.translation()(r));
  }
  float* best = buffer.data();
  nearestSquaredDistances(rt, b.camera.data(), b.world.data(), n, per_pixel_, best, best + n, best + 2 * n,
                          best + 3 * n);
  for (size_t j = 0; j < n; ++j)
    if (best[j] < threshold2_) inliers->push_back(b.data[j]);
}

bool KabschEstimator::refit(const std::vector<size_t>& inliers, Model* model) const {
  if (inliers.size() < 3) return false;
  const Eigen::Matrix3f r = model->linear().cast<float>();
  const Eigen::Vector3f t = model->translation().cast<float>();
  // Moments about the first inlier's points (small second moments, so no cancellation in the centring).
  const Eigen::Vector3f oc = camera_[inliers.front()];
  Eigen::Vector3f ow = Eigen::Vector3f::Zero();
  KabschMoments m;
  for (size_t k = 0; k < inliers.size(); ++k) {
    const size_t i = inliers[k];
    const Eigen::Vector3f* w = world_.data() + i * per_pixel_;
    const int which = nearestPrediction(r * camera_[i] + t, w, per_pixel_);
    if (k == 0) ow = w[which];
    m.add((camera_[i] - oc).cast<double>(), (w[which] - ow).cast<double>());
  }
  return solveKabsch(m, oc.cast<double>(), ow.cast<double>(), model) == 1;
}

bool KabschEstimator::refitIncremental(const size_t* inliers, size_t count, RefitState* state, Model* model) const {
  if (count > 0) {
    const Eigen::Matrix3f r = model->linear().cast<float>();
    const Eigen::Vector3f t = model->translation().cast<float>();
    for (size_t k = 0; k < count; ++k) {
      const size_t i = inliers[k];
      const Eigen::Vector3f* w = world_.data() + i * per_pixel_;
      const int which = nearestPrediction(r * camera_[i] + t, w, per_pixel_);
      if (state->moments.n == 0) {  // moments about the first inlier's points, as refit
        state->origin_camera = camera_[i];
        state->origin_world = w[which];
      }
      state->moments.add((camera_[i] - state->origin_camera).cast<double>(),
                         (w[which] - state->origin_world).cast<double>());
    }
  }
  if (state->moments.n < 3) return false;
  Pose refitted;
  if (solveKabsch(state->moments, state->origin_camera.cast<double>(), state->origin_world.cast<double>(), &refitted) != 1)
    return false;
  *model = refitted;
  return true;
}

}  // namespace btrf
