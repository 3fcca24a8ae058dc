#pragma once
// Options of the refinement against the scene's map (map_refinement.h), apart so that the pipeline's options need
// no PCL header.

namespace btrf {

struct MapRefinementOptions {
  // 1 (the default): refine every accepted pose (docs/results.md, "Refined against the training map": the far view
  // gains 12.5 points). 0: never. A model without a map file never refines.
  int enabled = 1;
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
  // ... and so is one whose matched points lie farther than this from the map's surfaces (RMS of the point-to-plane
  // distances, metres): the map does not explain the view (a part of the scene the training never saw), and the
  // refinement there moves the pose away as often as nearer. 0.012: above every fold pose of btrf_train's
  // cross-validation on redkitchen's train.txt, train_far.txt and the SLAM bag (at most 7.6 mm) and below the
  // synthetic scene's unseen views (14-17 mm against 2 mm in trained ones; docs/results.md).
  double max_residual_m = 0.012;
  // The covariance of a refined pose: the forest's (or the keypoint stage's) calibrated covariance times this.
  // 0.5: the calibration's loss on the refined poses of btrf_train's folds fits 0.31-0.74 over redkitchen's
  // train.txt, train_far.txt, the SLAM bag and the synthetic scene (docs/results.md, "Refined against the training
  // map": 0.31 the bag, 0.74 train.txt, 0.61 train_far.txt, 0.45 the synthetic scene; 0.5 is their geometric mean).
  // 1: the forest's as it is.
  double covariance_scale = 0.5;
  void validate() const;  // throws btrf::Error naming the bad field
};

}  // namespace btrf
