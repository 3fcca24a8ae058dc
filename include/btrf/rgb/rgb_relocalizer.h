#pragma once
// The RGB-only facade: a colour image with its intrinsics in, a camera pose with its quality out (the same
// RelocalizationResult as the RGB-D Relocalizer). SIFT keypoints -> forest with backtracking -> descriptor
// distance filter -> P3P in preemptive RANSAC -> Levenberg-Marquardt refinement on the inliers.
#include <memory>

#include "btrf/frame.h"
#include "btrf/ransac/pnp_estimator.h"
#include "btrf/ransac/preemptive_ransac.h"
#include "btrf/relocalizer.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

struct RgbRelocalizerOptions {
  RgbPredictionOptions prediction;
  PreemptiveRansacOptions ransac = defaultRansac();
  PnpEstimatorOptions pnp;
  int max_keypoints = 0;  // strongest query keypoints (0: the model's SIFT setting)
  int min_inliers = 20;   // fewer final inliers is a failure
  double min_inlier_ratio = 0.0;
  int threads = 0;  // SIFT (OpenCV's threads aside) and forest prediction; 0: all
  // RANSAC's loops are small (tens of hypotheses): one thread avoids OpenMP barriers, which cost more than
  // the work when other processes compete for the cores (measured 30 ms against 250 ms on 2 busy cores).
  int ransac_threads = 1;
  void validate() const;
  static PreemptiveRansacOptions defaultRansac() {
    PreemptiveRansacOptions o;
    o.num_hypotheses = 64;
    o.batch_size = 1000;
    return o;
  }
};

class RgbRelocalizer {
 public:
  RgbRelocalizer(std::shared_ptr<const RgbForest> forest, const RgbRelocalizerOptions& options);
  // Uses frame.color and frame.camera only (any depth is ignored). Never throws on bad data: an invalid
  // frame or too few keypoints/correspondences is a failure with its reason.
  RelocalizationResult relocalize(const RgbdFrame& frame) const;
  const RgbRelocalizerOptions& options() const { return options_; }
  const RgbForest& forest() const { return *forest_; }

 private:
  std::shared_ptr<const RgbForest> forest_;
  RgbRelocalizerOptions options_;
};

}  // namespace btrf
