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
  // 1: the forest's as it is. 1 since the verifier (2026-12-25): refined poses only where the map explains 95 % of the
  // frame within 1 cm, and there the cross-validation folds of both scenes put more poses inside their 95 % ellipsoid
  // with 1 than with 0.5 (redkitchen A+B 85.5 against 80.0 %, TUM A+B 91.3 against 86.1 %, TUM F 77.8 against
  // 66.7 %).
  double covariance_scale = 1.0;
  // The pose's own inlier correspondences (forest or keypoints: camera point -> scene point) join the point-to-plane
  // terms, each a 3-D residual with this noise (Huber): where the map's planes let the pose slide, the
  // correspondences hold it (docs/results.md, "A verifier that picks or refuses"). 0: the geometry alone.
  double correspondence_sigma_m = 0.03;
  void validate() const;  // throws btrf::Error naming the bad field
};

// The verifier (RgbdRelocalizer with a map): every candidate pose of a frame (the forest's, the keypoint stage's,
// each refined against the map) is scored by the share of the frame's valid-depth points that the map explains at
// that pose (MapRefiner::agreement); the best is taken, and none when the best explains too little or a candidate
// that disagrees with it explains nearly as much.
struct PoseVerifierOptions {
  int enabled = 1;             // 0: no verifier (the inlier bars alone accept; a refinement is kept as it comes)
  int pixel_stride = 8;        // every stride-th pixel in u and v
  int render_stride = 8;       // the map rendered from the pose into cells of this many pixels a side
  double inlier_m = 0.03;      // a point within this of the map's surface (point-to-plane, and of a map point within 2x)
  // |cos| of the angle between the point's normal (from its depth neighbours 6 pixels away) and the map's at least
  // this. 0 (the default): no normal test. Kinect depth at 2-3 m is too noisy for a normal from neighbours: at
  // 0.7 training frames of the synthetic scene at their true pose had 28-57 % of their points explained, 97-100 %
  // without the test.
  double min_normal_cos = 0.0;
  // A best candidate explaining less of the frame is refused. 0.45: below the least share of any correct pose of the
  // six cross-validation folds of both scenes (0.489, TUM fold A; redkitchen's least 0.634, fold F); with the
  // inlier bars off it refuses 5 of the 11 wrong forest poses of TUM folds A and F.
  double min_share = 0.45;
  // And a best candidate the map explains less than weak_share of needs an inlier ratio of at least
  // weak_inlier_ratio: the geometry alone does not vouch for it. 0.65 and 0.25: on TUM far fold G the six wrong
  // poses the inlier bars let through (55-175 cm off, 7-178 deg) had shares of 0.49-0.64 and ratios of 0.22-0.23;
  // no correct pose of the eight folds of both scenes (724 poses) had both below, except two already below min_share.
  double weak_share = 0.65;
  double weak_inlier_ratio = 0.25;
  // A candidate farther than these from the best one disagrees with it; one that explains at least
  // disagree_share x the best's share then leaves the frame without a pose (the evidence cannot tell them apart).
  double disagree_m = 0.10;
  double disagree_deg = 5.0;
  double disagree_share = 0.9;
  // The finer bar: the share of the frame within fine_m of the map decides between a refined pose and its
  // unrefined one (at inlier_m both explain nearly all of a view the map has seen). The refined pose replaces the
  // unrefined one when its fine share is at least the unrefined one's + refine_margin (negative: also a little
  // less; -1: always).
  double fine_m = 0.01;
  double refine_margin = 0.0;
  // And only a pose whose own fine share is at least this is refined (0: every pose). The refinement moved every
  // pose of the far-view folds about 1 cm away from the truth (redkitchen F: 2 cm / 2 deg 95 % unrefined, 17 %
  // refined), where the map explains less of the frame within fine_m than in the views it was built from.
  // 0.95: of 0.8, 0.9, 0.95 and none (scripts/cross_validate.sh on both scenes' folds), the one that keeps the far folds
  // at their unrefined figures (redkitchen F 95 % within 2 cm / 2 deg, as unrefined) and refines where it helps
  // (redkitchen A+B median 1.13 -> 1.06 cm, TUM A+B 1.86 -> 1.82 cm).
  double refine_above_fine_share = 0.95;
  // The keypoint stage (models with a keypoint map) also runs when the forest's pose explains less than this (0: only
  // as KeypointStageOptions says), and its pose competes with the forest's.
  double keypoints_below_share = 0.45;  // min_share: where the forest's pose would be refused
  // The SIFT forest's candidate (a model with one, RgbdRelocalizerOptions::sift_candidate) runs when the forest
  // gives no pose or one the map explains less than this of the frame (above 1: on every frame).
  double sift_below_share = 0.45;
  // The covariance of the pose given is multiplied by (covariance_share / share)^2 when the map explains less than
  // covariance_share of the frame (0: never): a pose on a half-seen view says so.
  double covariance_share = 0.0;
  void validate() const;  // throws btrf::Error naming the bad field
};

}  // namespace btrf
