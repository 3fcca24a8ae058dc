#include "btrf/pipeline/model_set.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>
#include <sstream>

#include "btrf/error.h"
#include "btrf/geometry/pose_uncertainty.h"

namespace btrf {
namespace {

// The adjoint of target_from_source for world-side perturbations (translation, then rotation): a perturbation
// exp(d) on the source side is exp(Ad d) on the target side.
Covariance6d adjoint(const Pose& m) {
  const Eigen::Matrix3d r = m.linear();
  const Eigen::Vector3d t = m.translation();
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Covariance6d a = Covariance6d::Zero();
  a.topLeftCorner<3, 3>() = r;
  a.topRightCorner<3, 3>() = tx * r;
  a.bottomRightCorner<3, 3>() = r;
  return a;
}

double angleDeg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(Eigen::Matrix3d(a.linear() * b.linear().transpose())).angle() * 180.0 / M_PI;
}

// What ranks two verified poses: the share of the frame the map explains (the verifier's), else the inlier ratio.
double support(const RelocalizationResult& r) {
  return r.map_share >= 0.0 ? r.map_share : r.inlier_ratio;
}

}  // namespace

void ModelSetOptions::validate() const {
  if (screen_pixels < 3) throw Error("model set screen_pixels must be >= 3");
  if (screen_hypotheses < 1) throw Error("model set screen_hypotheses must be >= 1");
  if (!(screen_keep_ratio >= 0.0 && screen_keep_ratio <= 1.0)) throw Error("model set screen_keep_ratio must be in [0, 1]");
  if (max_full < 1) throw Error("model set max_full must be >= 1");
  if (!(ambiguous_share > 0.0 && ambiguous_share <= 1.0)) throw Error("model set ambiguous_share must be in (0, 1]");
  if (!(disagree_m > 0.0) || !(disagree_deg > 0.0)) throw Error("model set disagree_m and disagree_deg must be > 0");
}

PosePrior transformPrior(const PosePrior& prior, const Pose& target_from_source) {
  PosePrior p = prior;
  p.world_from_camera = target_from_source * prior.world_from_camera;
  const Covariance6d a = adjoint(target_from_source);
  p.covariance = a * prior.covariance * a.transpose();
  return p;
}

void transformResult(const Pose& target_from_source, RelocalizationResult* r) {
  r->world_from_camera = target_from_source * r->world_from_camera;
  const Covariance6d a = adjoint(target_from_source);
  r->covariance = a * r->covariance * a.transpose();
  r->gauss_newton_covariance = a * r->gauss_newton_covariance * a.transpose();
  for (Eigen::Vector3f& p : r->inlier_world_points) p = (target_from_source * p.cast<double>()).cast<float>();
  for (PoseCandidate& c : r->candidates) c.world_from_camera = target_from_source * c.world_from_camera;
}

ModelSet::ModelSet(std::vector<ModelEntry> models, const ModelSetOptions& options)
    : models_(std::move(models)), options_(options) {
  options_.validate();
  if (models_.empty()) throw Error("a model set needs at least one model");
  std::set<std::string> names;
  for (const ModelEntry& m : models_) {
    if (!m.relocalizer) throw Error("model set: model '" + m.name + "' has no relocalizer");
    if (m.name.empty()) throw Error("model set: every model needs a name");
    if (!names.insert(m.name).second) throw Error("model set: two models are named '" + m.name + "'");
    if (m.relocalizer->kind() != models_.front().relocalizer->kind())
      throw Error("model set: '" + m.name + "' is an " + toString(m.relocalizer->kind()) + " model, '" +
                  models_.front().name + "' an " + toString(models_.front().relocalizer->kind()) +
                  " one: a set holds models of one kind");
  }
  // The first stage: the RGB-D pipeline on a few pixels, a short RANSAC, nothing after it.
  PipelineOptions screen;
  screen.rgbd.num_pixels = options_.screen_pixels;
  screen.rgbd.ransac.num_hypotheses = options_.screen_hypotheses;
  screen.rgbd.keypoints.enabled = 0;
  screen.rgbd.map_refinement.enabled = 0;
  screen.rgbd.refine_thresholds_m.clear();
  screen.rgbd.sift_candidate = 0;
  screen.rgbd.min_inliers = 3;  // a score, not a pose: no bar
  screen.rgbd.min_inlier_ratio = 0.0;
  screen.rgbd.min_inlier_ratio_cv_factor = 0.0;
  for (const ModelEntry& m : models_)
    screens_.push_back(m.relocalizer->kind() == ModelKind::kRgbd && models_.size() > 1
                           ? m.relocalizer->withOptions(screen)
                           : nullptr);
}

std::shared_ptr<const Relocalizer> ModelSet::withOptions(const PipelineOptions& options) const {
  std::vector<ModelEntry> models = models_;
  for (ModelEntry& m : models) m.relocalizer = m.relocalizer->withOptions(options);
  return std::make_shared<const ModelSet>(std::move(models), options_);
}

std::string ModelSet::describe() const {
  std::ostringstream s;
  s << models_.size() << " models:";
  for (size_t i = 0; i < models_.size(); ++i)
    s << (i ? "; " : " ") << models_[i].name << " (" << models_[i].relocalizer->describe() << ")";
  return s.str();
}

RelocalizationResult ModelSet::relocalize(const RgbdFrame& frame, const PosePrior* prior) const {
  const size_t n = models_.size();
  std::vector<PosePrior> priors;
  if (prior)
    for (const ModelEntry& m : models_) priors.push_back(transformPrior(*prior, m.map_from_model.inverse()));
  const auto prior_of = [&](size_t i) { return prior ? &priors[i] : nullptr; };
  // The first stage's inliers per model (a model without one: ranked first, it runs fully).
  std::vector<double> screen(n, 0.0);
  double screen_ms = 0.0;
  for (size_t i = 0; i < n; ++i) {
    if (!screens_[i]) {
      screen[i] = 1e18;
      continue;
    }
    // The share of the frame the model's map explains at the short RANSAC's pose (the verifier's, on the forest's
    // pose alone: a score comparable across models), else the inlier ratio (a model without a map).
    const RelocalizationResult s = screens_[i]->relocalize(frame, prior_of(i));
    screen[i] = s.map_share >= 0.0 ? s.map_share : (s.inliers > 0 ? s.inlier_ratio : 0.0);
    screen_ms += s.timings.total_ms;
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return screen[a] > screen[b]; });
  std::vector<RelocalizationResult> full(n);
  std::vector<bool> ran(n, false);
  const auto run = [&](size_t i) {
    full[i] = models_[i].relocalizer->relocalize(frame, prior_of(i));
    ran[i] = true;
  };
  for (size_t k = 0; k < n && static_cast<int>(k) < options_.max_full; ++k) {
    const size_t i = order[k];
    if (k > 0 && !(screen[i] >= options_.screen_keep_ratio * screen[order[0]])) break;
    run(i);
  }
  const auto any_success = [&] {
    for (size_t i = 0; i < n; ++i)
      if (ran[i] && full[i].success) return true;
    return false;
  };
  if (!any_success())  // the first stage only orders: a frame the first models cannot place is asked of every model
    for (size_t i : order)
      if (!ran[i]) run(i);
  // The best verified pose, in the map frame; refused when another model explains the frame nearly as well at a
  // pose elsewhere.
  int best = -1;
  for (size_t i = 0; i < n; ++i) {
    if (!ran[i] || !full[i].success) continue;
    transformResult(models_[i].map_from_model, &full[i]);
    if (best < 0 || support(full[i]) > support(full[best])) best = static_cast<int>(i);
  }
  RelocalizationResult out;
  if (best < 0) {
    // No model gave a pose: the first-ranked model's outcome says why.
    out = ran[order[0]] ? full[order[0]] : RelocalizationResult{};
    std::ostringstream m;
    m << "no model of " << n << " gives a pose";
    if (!out.failure_reason.empty()) m << " (" << models_[order[0]].name << ": " << out.failure_reason << ")";
    out.success = false;
    out.failure_reason = m.str();
    out.model = -1;
    out.model_name.clear();
  } else {
    out = full[best];
    out.model = best;
    out.model_name = models_[best].name;
    for (size_t i = 0; i < n; ++i) {
      if (static_cast<int>(i) == best || !ran[i] || !full[i].success) continue;
      const double dt = (full[i].world_from_camera.translation() - out.world_from_camera.translation()).norm();
      const double dr = angleDeg(full[i].world_from_camera, out.world_from_camera);
      if ((dt > options_.disagree_m || dr > options_.disagree_deg) &&
          support(full[i]) >= options_.ambiguous_share * support(out)) {
        std::ostringstream m;
        m.precision(3);
        m << "cannot tell the models apart: " << models_[best].name << " and " << models_[i].name
          << " both explain the frame (" << 100.0 * support(out) << " and " << 100.0 * support(full[i])
          << " %) at poses " << dt << " m, " << dr << " deg apart in the map frame; a prior near one decides";
        out.success = false;
        out.failure_reason = m.str();
        out.model = -1;
        out.model_name.clear();
        break;
      }
    }
  }
  double total = screen_ms;
  for (size_t i = 0; i < n; ++i)
    if (ran[i]) total += full[i].timings.total_ms;
  out.timings.total_ms = total;
  return out;
}

}  // namespace btrf
