#pragma once
// Options of the RGB-D pipeline (RgbdRelocalizer). Their ROS parameter / CLI flag names, ranges and
// documentation are in the options table (btrf/pipeline/options_table.h).
#include <cstdint>
#include <vector>

#include "btrf/forest/forest.h"
#include "btrf/map/map_refinement_options.h"
#include "btrf/ransac/kabsch_estimator.h"
#include "btrf/ransac/preemptive_ransac.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

// The keypoint stage of models with a keypoint map (forest/keypoint_map.h; docs/results.md, "Keypoints matched
// to the training keyframes"): the query's SIFT keypoints matched to the map, lifted with the query depth, Kabsch
// in RANSAC. Its pose replaces the forest's outcome when it has at least min_inliers inliers.
struct KeypointStageOptions {
  int enabled = 1;  // 0: never
  // The stage runs when the forest gives no pose, or one with an inlier ratio below this. 0 (the default): only
  // when it gives none. Chosen by cross-validation on training frames: on the far fold (F), where the forest's
  // accepted poses have ratios of 0.26-0.59 and are all within 5 cm / 5 deg, the stage's own poses are 81 %
  // within (a 2 deg bias), so replacing accepted forest poses (0.5) loses 19 points there.
  double below_inlier_ratio = 0.0;
  float ratio = 0.8f;        // Lowe's ratio test, against the nearest descriptor of another point
  double distinct_m = 0.05;  // map points this close to the nearest are the same point
  double inlier_threshold_m = 0.05;
  // Fewer inliers: no keypoint pose. The correct keypoint poses of the cross-validation folds had 35 or more
  // (A 41, B 54, F 35); 30 keeps them all.
  int min_inliers = 30;
  int hypotheses = 1024;  // preemptive RANSAC's K (valid, rigid minimal samples)
  void validate() const;  // throws btrf::Error naming the bad field
};

struct RgbdRelocalizerOptions {
  // Query pixels with valid depth per frame. 3000 (5000 before 2026-12-18): chosen by cross-validation on training
  // frames (scripts/cross_validate.sh; docs/results.md, "Choosing num_pixels"): the same share within 5 cm / 5 deg
  // as 5000, 1.5x faster.
  int num_pixels = 3000;
  PredictionOptions prediction;  // N_max etc.; offset_scale is set from the frame's focal length
  PreemptiveRansacOptions ransac;
  KabschEstimatorOptions kabsch;
  // After RANSAC (inlier threshold kabsch.inlier_threshold_m), the pose is refined again on the inliers within
  // each of these tighter thresholds in turn (metres; empty: no extra stage), when RANSAC's inlier ratio is below
  // refine_below_inlier_ratio (1: always). The stages move the pose only: inliers, min_inlier_ratio and the
  // covariance are counted within inlier_threshold_m. Both chosen by cross-validation on training frames
  // (docs/results.md, "Tighter refinement stages"): far views (low inlier ratios) gain, near ones would lose.
  std::vector<double> refine_thresholds_m = {0.05, 0.03};
  double refine_below_inlier_ratio = 0.3;
  int min_inliers = 30;  // fewer final inliers is a failure
  // Inliers / query pixels below this is a failure. Correct poses had at least 30 % on redkitchen and 12 % on
  // the synthetic fixture scene; the fixture model's only wrong pose over 25 cm, 4.4 % (docs/reliability.md).
  double min_inlier_ratio = 0.08;
  // And below this factor times the model's fitted_inlier_ratio_p5 (the 5th percentile of the inlier ratios of the
  // correct poses of btrf_train's cross-validation, geometry/pose_uncertainty.h) is a failure too: the ratio of a
  // correct pose depends on the scene, the model and the sampling, so the bar comes from the model's own held-out
  // frames. No effect on models without it (trained with --calibration-folds 0, format 3 and older, trained live).
  // 0.5 chosen on the far-view cross-validation fold (docs/results.md, "Wrong poses"): the largest correct-pose
  // ratio range kept and the wrong pose rejected.
  double min_inlier_ratio_cv_factor = 0.5;
  // The SIFT forest's search when the model has one (RgbdRelocalizer's sift): N_max and the descriptor distance.
  RgbPredictionOptions sift_prediction;
  // The SIFT forest's weight against the forest pixels: each keypoint correspondence enters the RANSAC this many
  // times (in the minimal samples, the inlier counts, the inlier ratio and the refit). 1: one pixel each.
  int sift_weight = 1;
  // With the verifier (a model with a map), the SIFT forest gives a pose of its own, a candidate beside the forest's
  // and the keypoint stage's, run where verifier.sift_below_share says, and its correspondences stay out of the
  // forest's RANSAC: 1, Kabsch on its keypoints with depth (the keypoint stage's RANSAC settings); 2, PnP on its
  // keypoints (the RGB-only pipeline). 0: they join the forest's RANSAC (sift_weight), as always without a verifier.
  int sift_candidate = 1;
  KeypointStageOptions keypoints;
  // Models with a map beside them (MODEL.map.pcd, btrf_train's default): every accepted pose, the forest's or the
  // keypoint stage's, refined against the map's surfaces with the pose as a prior (map/map_refinement.h).
  MapRefinementOptions map_refinement;
  // Models with a map: the verifier that weighs every candidate pose against the frame's depth and picks or
  // refuses (map/map_refinement_options.h).
  PoseVerifierOptions verifier;
  uint64_t seed = 7;  // pixel sampling (the same frame gives the same pose)
  int threads = 0;    // 0: all; applies to prediction and RANSAC
  void validate() const;
};

}  // namespace btrf
