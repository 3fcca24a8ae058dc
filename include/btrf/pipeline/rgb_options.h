#pragma once
// Options of the RGB-only pipeline (RgbRelocalizer): first-class knobs with their own defaults, not derived
// from the RGB-D ones. Names, ranges and documentation: the options table (btrf/pipeline/options_table.h).
#include "btrf/ransac/pnp_estimator.h"
#include "btrf/ransac/preemptive_ransac.h"
#include "btrf/rgb/point_map.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

struct RgbRelocalizerOptions {
  RgbPredictionOptions prediction;
  PreemptiveRansacOptions ransac = defaultRansac();
  PnpEstimatorOptions pnp;
  GuidedMatchingOptions guided;  // second stage against the model's point map (radius_px 0: off)
  int max_keypoints = 0;  // strongest query keypoints (0: the model's SIFT setting)
  int min_inliers = 20;   // fewer final inliers is a failure
  // And fewer than this factor times the model's fitted_inliers_p5 (the 5th percentile of the inlier counts of its
  // cross-validated poses within 5 cm / 5 deg, geometry/pose_uncertainty.h; 0 in models without it) is a failure
  // too. The count, not the ratio: wrong RGB poses have ratios as high as right ones (docs/rgb_only.md).
  double min_inliers_cv_factor = 0.5;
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

}  // namespace btrf
