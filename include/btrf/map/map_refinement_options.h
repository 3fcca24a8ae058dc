#pragma once
// Options of the refinement against the scene's map (map_refinement.h), apart so that the pipeline's options need
// no PCL header.

namespace btrf {

struct MapRefinementOptions {
  // 1: refine. 0 (the default): never, until a refined pose's covariance passes the package's calibration checks
  // (docs/results.md, "Refined against the training map": the far view gains 12.5 points, but the covariance
  // fitted on refined poses is too confident for the odometry gate on the synthetic fixture, and the forest's too
  // conservative on test.txt). A model without a map file never refines either.
  int enabled = 0;
  // The prior's information is this times the inverse of the pose's Gauss-Newton covariance (every inlier counted
  // as an independent measurement, RelocalizationResult::gauss_newton_covariance). 0: the geometry alone (plain
  // point-to-plane ICP). 0.3 (the default): the smallest of 0.1, 0.2, 0.3, 0.5, 0.7, 1 and 10 that loses no pose
  // (5 cm / 5 deg) of the cross-validation folds A, B and F (docs/results.md, "Refined against the training map").
  double prior_weight = 0.3;
  int pixel_stride = 8;          // every stride-th query pixel in u and v (about 4800 points of 640 x 480)
  double max_distance_m = 0.05;  // a query point farther than this from its nearest map point is left out
  double sigma_m = 0.01;         // point-to-plane noise; residuals above it are down-weighted (Huber)
  int iterations = 10;           // Gauss-Newton steps at most (it stops when a step moves under 1e-5)
  int min_points = 100;          // fewer query points near the map: the pose stays
  // A refinement that moves the pose farther than these from where it started is dropped (the pose stays).
  double max_shift_m = 0.1;
  double max_turn_deg = 5.0;
  void validate() const;  // throws btrf::Error naming the bad field
};

}  // namespace btrf
