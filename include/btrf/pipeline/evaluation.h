#pragma once
// Accuracy the 7-Scenes way: % of frames within 5 cm and 5 degrees (and 2/2, 10/10), median errors.
// A frame without a pose counts as wrong, with infinite error in the medians.
#include <string>
#include <vector>

#include "btrf/pipeline/rgbd_relocalizer.h"

namespace btrf {

struct FrameEvaluation {
  std::string name;
  bool success = false;
  std::string failure_reason;
  double translation_cm = 0.0;  // infinite when there is no pose
  double rotation_deg = 0.0;
  int inliers = 0;
  double inlier_ratio = 0.0;
  Pose world_from_camera = Pose::Identity();  // the estimate (meaningful when success)
  // NEES of the pose against the truth under its covariance (geometry/pose_uncertainty.h): 6-dof, position,
  // rotation; infinite when there is no pose.
  PoseNees nees;
  StageTimings timings;
  int keypoint_matches = -1;  // RelocalizationResult's
  bool from_keypoints = false;
  int map_points = -1;  // RelocalizationResult's
  double map_residual_mm = -1.0;
  bool map_refined = false;
  double map_share = -1.0;  // RelocalizationResult's
  // The verifier's candidates (RelocalizationResult::candidates) with their errors against the truth (infinite
  // without one).
  struct Candidate {
    PoseCandidate pose;
    double translation_cm = 0.0, rotation_deg = 0.0;
  };
  std::vector<Candidate> candidates;
};

constexpr double kWrongTranslationCm = 25.0;
constexpr double kWrongRotationDeg = 10.0;

struct EvaluationSummary {
  int frames = 0;
  int frames_without_pose = 0;
  // Poses given (success) more than kWrongTranslationCm or kWrongRotationDeg off: what a user would act on wrongly.
  int wrong_accepted = 0;
  double pct_5cm_5deg = 0.0;
  double pct_2cm_2deg = 0.0;
  double pct_10cm_10deg = 0.0;
  double median_translation_cm = 0.0;
  double median_rotation_deg = 0.0;
  // Is the covariance calibrated? Over the poses given (wrong ones too): the median 6-dof and position NEES
  // (calibrated: 5.35 and 2.37) and the % inside their own 95 % ellipsoid (calibrated: 95 %). 0 without poses.
  double median_nees = 0.0;
  double median_position_nees = 0.0;
  double inside_95_pct = 0.0;
  // Per-stage medians; total_ms is the median time per frame, keypoint_ms the median over the frames where the
  // keypoint stage ran (0 when it ran on none), map_ms the same for the map refinement.
  StageTimings median_timings;
};

// Evaluates one relocalization against the frame's ground truth (rotations projected onto SO(3)).
FrameEvaluation evaluateFrame(const RgbdFrame& frame, const RelocalizationResult& result);
EvaluationSummary summarize(const std::vector<FrameEvaluation>& frames);
double percentWithin(const std::vector<FrameEvaluation>& frames, double cm, double deg);
double median(std::vector<double> values);
// The p-th percentile by nearest rank (the smallest value with at least p % of the values at or below it; p in
// [0, 100]); 0 for no values.
double percentile(std::vector<double> values, double p);

}  // namespace btrf
