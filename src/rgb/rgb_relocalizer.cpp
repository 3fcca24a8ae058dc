#include "btrf/rgb/rgb_relocalizer.h"

#include <chrono>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "btrf/error.h"

namespace btrf {
namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

void RgbRelocalizerOptions::validate() const {
  prediction.validate();
  ransac.validate();
  pnp.validate();
  if (max_keypoints < 0) throw Error("max_keypoints must be >= 0");
  if (min_inliers < 4) throw Error("min_inliers must be >= 4");
  if (!(min_inlier_ratio >= 0.0 && min_inlier_ratio <= 1.0)) throw Error("min_inlier_ratio must be in [0, 1]");
  if (threads < 0) throw Error("threads must be >= 0");
  if (ransac_threads < 0) throw Error("ransac_threads must be >= 0");
}

RgbRelocalizer::RgbRelocalizer(std::shared_ptr<const RgbForest> forest, const RgbRelocalizerOptions& options)
    : forest_(std::move(forest)), options_(options) {
  if (!forest_ || forest_->numTrees() == 0) throw Error("RgbRelocalizer needs a trained RGB forest");
  options_.validate();
}

RelocalizationResult RgbRelocalizer::relocalize(const RgbdFrame& frame) const {
  RelocalizationResult r;
  const auto t_start = std::chrono::steady_clock::now();
  try {
    frame.camera.validate();
    if (frame.color.empty() || frame.color.type() != CV_8UC3) throw Error("the colour image must be 8-bit BGR");
    if (frame.color.cols != frame.camera.width || frame.color.rows != frame.camera.height)
      throw Error("the colour image size differs from the camera model");
  } catch (const Error& e) {
    r.failure_reason = e.what();
    return r;
  }
  auto t0 = std::chrono::steady_clock::now();
  SiftOptions sift = forest_->trainingOptions().sift;
  if (options_.max_keypoints > 0) sift.max_keypoints = options_.max_keypoints;
  SiftKeypoints kp;
  std::vector<float> descriptors;
  try {
    kp = detectRootSift(frame.color, sift);
    descriptors = forest_->projection().projectAll(kp.root_sift);
  } catch (const std::exception& e) {
    r.failure_reason = std::string("feature extraction failed: ") + e.what();
    return r;
  }
  r.timings.descriptor_ms = msSince(t0);
  if (kp.pixels.size() < 4) {
    r.failure_reason = "too few SIFT keypoints (" + std::to_string(kp.pixels.size()) + ")";
    r.timings.total_ms = msSince(t_start);
    return r;
  }

  t0 = std::chrono::steady_clock::now();
  RgbPredictionOptions prediction = options_.prediction;
  prediction.threads = options_.threads;
  std::vector<RgbPrediction> predictions;
  r.leaves_examined = forest_->predict(descriptors, prediction, &predictions);
  const size_t t_count = forest_->numTrees();
  // Keypoints with at least one prediction within the descriptor distance (CSR layout for the estimator).
  std::vector<Eigen::Vector2f> pixels;
  std::vector<Eigen::Vector3f> world;
  std::vector<int> first{0};
  for (size_t i = 0; i < kp.pixels.size(); ++i) {
    const size_t before = world.size();
    for (size_t t = 0; t < t_count; ++t) {
      const RgbPrediction& p = predictions[i * t_count + t];
      if (p.distance <= options_.prediction.max_descriptor_distance) world.push_back(p.point);
    }
    if (world.size() == before) continue;
    pixels.push_back(kp.pixels[i]);
    first.push_back(static_cast<int>(world.size()));
  }
  r.timings.forest_ms = msSince(t0);
  r.correspondences = static_cast<int>(pixels.size());
  if (pixels.size() < static_cast<size_t>(options_.min_inliers)) {
    r.failure_reason = std::to_string(pixels.size()) + " of " + std::to_string(kp.pixels.size()) +
                       " keypoints have a prediction within the descriptor distance " +
                       std::to_string(options_.prediction.max_descriptor_distance) + ": cannot give min_inliers " +
                       std::to_string(options_.min_inliers);
    r.timings.total_ms = msSince(t_start);
    return r;
  }

  const PnpEstimator estimator(pixels, world, first, frame.camera, options_.pnp);
  PreemptiveRansacOptions ransac = options_.ransac;
  ransac.threads = options_.ransac_threads;
  const auto result = preemptiveRansac(estimator, ransac);
  if (!takeRansacOutcome(result, t_start, &r)) return r;
  // Final Levenberg-Marquardt on every inlier (the RANSAC refits used a subset), then the inliers again.
  Pose camera_from_world = result.model;
  std::vector<size_t> inliers = result.inliers;
  const auto t_refine = std::chrono::steady_clock::now();
  {
    std::vector<Eigen::Vector3d> w;
    std::vector<Eigen::Vector2d> px;
    for (size_t i : inliers) {
      int which = -1;
      estimator.residual2(camera_from_world, i, &which);
      if (which < 0) continue;
      w.push_back(world[which].cast<double>());
      px.push_back(pixels[i].cast<double>());
    }
    Pose refined = camera_from_world;
    if (refinePnp(w, px, frame.camera, 2 * options_.pnp.refine_max_iterations, &refined)) {
      std::vector<size_t> now;
      for (size_t i = 0; i < pixels.size(); ++i)
        if (estimator.isInlier(refined, i)) now.push_back(i);
      if (now.size() >= inliers.size()) {
        camera_from_world = refined;
        inliers.swap(now);
      }
    }
  }
  r.timings.refine_ms += msSince(t_refine);
  r.world_from_camera = camera_from_world.inverse();
  r.inliers = static_cast<int>(inliers.size());
  r.inlier_ratio = static_cast<double>(r.inliers) / static_cast<double>(pixels.size());
  std::vector<Eigen::Vector3d> w;
  std::vector<Eigen::Vector2d> px;
  double err = 0.0;
  for (size_t i : inliers) {
    int which = -1;
    const double e2 = estimator.residual2(camera_from_world, i, &which);
    if (which < 0) continue;
    err += std::sqrt(e2);
    w.push_back(world[which].cast<double>());
    px.push_back(pixels[i].cast<double>());
    r.inlier_world_points.push_back(world[which]);
  }
  // mean_inlier_error_m: the mean reprojection error in pixels converted to metres at the inliers' depth.
  double depth_sum = 0.0;
  for (const auto& p : w) depth_sum += (camera_from_world * p).z();
  if (!w.empty()) {
    const double mean_px = err / w.size(), mean_depth = depth_sum / w.size();
    r.mean_inlier_error_m = mean_px * mean_depth / frame.camera.fx;
  }
  if (w.size() >= 4) r.covariance = pnpPoseCovariance(camera_from_world, w, px, frame.camera);
  r.timings.total_ms = msSince(t_start);
  acceptByInliers(options_.min_inliers, options_.min_inlier_ratio, &r);
  return r;
}

}  // namespace btrf
