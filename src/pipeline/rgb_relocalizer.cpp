#include "btrf/pipeline/rgb_relocalizer.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "btrf/error.h"
#include "btrf/ransac/within_prior.h"

namespace btrf {
void RgbRelocalizerOptions::validate() const {
  prediction.validate();
  ransac.validate();
  pnp.validate();
  if (max_keypoints < 0) throw Error("max_keypoints must be >= 0");
  if (min_inliers < 4) throw Error("min_inliers must be >= 4");
  if (!(min_inlier_ratio >= 0.0 && min_inlier_ratio <= 1.0)) throw Error("min_inlier_ratio must be in [0, 1]");
  if (!(min_inliers_cv_factor >= 0.0 && min_inliers_cv_factor <= 1.0))
    throw Error("min_inliers_cv_factor must be in [0, 1]");
  if (threads < 0) throw Error("threads must be >= 0");
  if (ransac_threads < 0) throw Error("ransac_threads must be >= 0");
  guided.validate();
}

std::string RgbRelocalizer::describe() const {
  const CameraModel& c = forest_->camera();
  std::ostringstream s;
  s << "RGB model: " << forest_->numTrees() << " trees, " << forest_->dims() << "-d SIFT descriptors, trained with fx "
    << c.fx << " at " << c.width << "x" << c.height;
  return s.str();
}

namespace {

// Query keypoints with their forest predictions within the descriptor distance, in the CSR layout of the
// estimator: keypoint i's predictions are world[first[i], first[i + 1]).
struct Matches {
  std::vector<Eigen::Vector2f> pixels;
  std::vector<Eigen::Vector3f> world;
  std::vector<int> first{0};
};

// Validates the frame and detects RootSIFT keypoints (projected as the model's descriptors); false with
// r->failure_reason when either fails.
bool detectKeypoints(const RgbdFrame& frame, const RgbForest& forest, const RgbRelocalizerOptions& options,
                     SiftKeypoints* kp, std::vector<float>* descriptors, RelocalizationResult* r) {
  try {
    frame.camera.validate();
    if (frame.color.empty() || frame.color.type() != CV_8UC3) throw Error("the colour image must be 8-bit BGR");
    if (frame.color.cols != frame.camera.width || frame.color.rows != frame.camera.height)
      throw Error("the colour image size differs from the camera model");
  } catch (const Error& e) {
    r->failure_reason = e.what();
    return false;
  }
  const auto t0 = std::chrono::steady_clock::now();
  SiftOptions sift = forest.trainingOptions().sift;
  if (options.max_keypoints > 0) sift.max_keypoints = options.max_keypoints;
  try {
    *kp = detectRootSift(frame.color, sift);
    *descriptors = forest.projection().projectAll(kp->root_sift);
  } catch (const std::exception& e) {
    r->failure_reason = std::string("feature extraction failed: ") + e.what();
    return false;
  }
  r->timings.descriptor_ms = msSince(t0);
  return true;
}

Matches matchKeypoints(const SiftKeypoints& kp, const std::vector<RgbPrediction>& predictions, size_t t_count,
                       float max_descriptor_distance) {
  Matches m;
  for (size_t i = 0; i < kp.pixels.size(); ++i) {
    const size_t before = m.world.size();
    for (size_t t = 0; t < t_count; ++t) {
      const RgbPrediction& p = predictions[i * t_count + t];
      if (p.distance <= max_descriptor_distance) m.world.push_back(p.point);
    }
    if (m.world.size() == before) continue;
    m.pixels.push_back(kp.pixels[i]);
    m.first.push_back(static_cast<int>(m.world.size()));
  }
  return m;
}

// Final Levenberg-Marquardt on every inlier (the RANSAC refits used a subset), then the inliers again; kept
// when it keeps at least as many inliers.
void refineOnAllInliers(const PnpEstimator& estimator, const Matches& m, const CameraModel& camera, int max_iterations,
                        Pose* camera_from_world, std::vector<size_t>* inliers) {
  std::vector<Eigen::Vector3d> w;
  std::vector<Eigen::Vector2d> px;
  for (size_t i : *inliers) {
    int which = -1;
    estimator.residual2(*camera_from_world, i, &which);
    if (which < 0) continue;
    w.push_back(m.world[which].cast<double>());
    px.push_back(m.pixels[i].cast<double>());
  }
  Pose refined = *camera_from_world;
  if (!refinePnp(w, px, camera, max_iterations, &refined)) return;
  std::vector<size_t> now;
  for (size_t i = 0; i < m.pixels.size(); ++i)
    if (estimator.isInlier(refined, i)) now.push_back(i);
  if (now.size() < inliers->size()) return;
  *camera_from_world = refined;
  inliers->swap(now);
}

// Inlier counts, mean error (reprojection error in pixels converted to metres at the inliers' depth), inlier
// scene points of the forest's correspondences, and covariance of the final pose (from the guided stage's
// matches when it ran: they are what the pose was fitted to).
void describeInliers(const PnpEstimator& estimator, const Matches& m, const CameraModel& camera,
                     const Pose& camera_from_world, const std::vector<size_t>& inliers,
                     const PoseCalibration& calibration, const GuidedMatches* guided, RelocalizationResult* r) {
  r->world_from_camera = camera_from_world.inverse();
  r->inliers = static_cast<int>(inliers.size());
  r->inlier_ratio = static_cast<double>(r->inliers) / static_cast<double>(m.pixels.size());
  std::vector<Eigen::Vector3d> w;
  std::vector<Eigen::Vector2d> px;
  double err = 0.0;
  for (size_t i : inliers) {
    int which = -1;
    const double e2 = estimator.residual2(camera_from_world, i, &which);
    if (which < 0) continue;
    err += std::sqrt(e2);
    w.push_back(m.world[which].cast<double>());
    px.push_back(m.pixels[i].cast<double>());
    r->inlier_world_points.push_back(m.world[which]);
  }
  double depth_sum = 0.0;
  for (const auto& p : w) depth_sum += (camera_from_world * p).z();
  if (!w.empty()) {
    const double mean_px = err / w.size(), mean_depth = depth_sum / w.size();
    r->mean_inlier_error_m = mean_px * mean_depth / camera.fx;
  }
  if (guided && guided->world.size() >= 4) {
    w = guided->world;
    px = guided->pixels;
  }
  if (w.size() >= 4) setPoseCovariance(pnpPoseCovariance(camera_from_world, w, px, camera), calibration, r);
}

}  // namespace

RelocalizationResult RgbRelocalizer::relocalize(const RgbdFrame& frame, const PosePrior* prior) const {
  RelocalizationResult r;
  const auto t_start = std::chrono::steady_clock::now();
  SiftKeypoints kp;
  std::vector<float> descriptors;
  if (!detectKeypoints(frame, *forest_, options_, &kp, &descriptors, &r)) return r;
  if (kp.pixels.size() < 4) {
    r.failure_reason = "too few SIFT keypoints (" + std::to_string(kp.pixels.size()) + ")";
    r.timings.total_ms = msSince(t_start);
    return r;
  }
  const auto t0 = std::chrono::steady_clock::now();
  RgbPredictionOptions prediction = options_.prediction;
  prediction.threads = options_.threads;
  std::vector<RgbPrediction> predictions;
  r.leaves_examined = forest_->predict(descriptors, prediction, &predictions);
  const Matches m = matchKeypoints(kp, predictions, forest_->numTrees(), options_.prediction.max_descriptor_distance);
  r.timings.forest_ms = msSince(t0);
  r.correspondences = static_cast<int>(m.pixels.size());
  if (m.pixels.size() < static_cast<size_t>(options_.min_inliers)) {
    r.failure_reason = std::to_string(m.pixels.size()) + " of " + std::to_string(kp.pixels.size()) +
                       " keypoints have a prediction within the descriptor distance " +
                       std::to_string(options_.prediction.max_descriptor_distance) + ": cannot give rgb_min_inliers " +
                       std::to_string(options_.min_inliers);
    r.timings.total_ms = msSince(t_start);
    return r;
  }
  const WithinPrior<PnpEstimator> estimator(prior, m.pixels, m.world, m.first, frame.camera, options_.pnp);
  PreemptiveRansacOptions ransac = options_.ransac;
  ransac.threads = options_.ransac_threads;
  const auto result = preemptiveRansac(estimator, ransac);
  if (!takeRansacOutcome(result, t_start, &r)) {
    if (prior && result.hypotheses == 0) r.failure_reason = kNoHypothesisWithinPrior;
    return r;
  }
  Pose camera_from_world = result.model;
  std::vector<size_t> inliers = result.inliers;
  const auto t_refine = std::chrono::steady_clock::now();
  refineOnAllInliers(estimator, m, frame.camera, 2 * options_.pnp.refine_max_iterations, &camera_from_world, &inliers);
  GuidedMatches guided;
  const bool guided_ok = guidedRefine(forest_->pointMap(), kp.pixels, descriptors, frame.camera, options_.guided,
                                      2 * options_.pnp.refine_max_iterations, &camera_from_world, &guided);
  if (guided_ok) {
    inliers.clear();
    for (size_t i = 0; i < m.pixels.size(); ++i)
      if (estimator.isInlier(camera_from_world, i)) inliers.push_back(i);
  }
  r.timings.refine_ms += msSince(t_refine);
  describeInliers(estimator, m, frame.camera, camera_from_world, inliers, forest_->poseCalibration(),
                  guided_ok ? &guided : nullptr, &r);
  r.timings.total_ms = msSince(t_start);
  const int cv_bar =
      static_cast<int>(std::ceil(options_.min_inliers_cv_factor * forest_->poseCalibration().fitted_inliers_p5));
  if (cv_bar > options_.min_inliers)
    acceptByInliers(cv_bar, options_.min_inlier_ratio, &r, "rgb_min_inlier_ratio",
                    "rgb_min_inliers_cv_factor x the model's cross-validated inlier count");
  else
    acceptByInliers(options_.min_inliers, options_.min_inlier_ratio, &r, "rgb_min_inlier_ratio", "rgb_min_inliers");
  checkPrior(prior, &r);
  return r;
}

}  // namespace btrf
