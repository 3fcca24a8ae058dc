#include "btrf/pipeline/evaluation.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace btrf {

FrameEvaluation evaluateFrame(const RgbdFrame& frame, const RelocalizationResult& result) {
  FrameEvaluation e;
  e.name = frame.name;
  e.success = result.success;
  e.failure_reason = result.failure_reason;
  e.inliers = result.inliers;
  e.inlier_ratio = result.inlier_ratio;
  e.world_from_camera = result.world_from_camera;
  e.timings = result.timings;
  e.keypoint_matches = result.keypoint_matches;
  e.from_keypoints = result.from_keypoints;
  e.map_points = result.map_points;
  e.map_residual_mm = result.map_residual_mm;
  e.map_refined = result.map_refined;
  e.map_share = result.map_share;
  for (const PoseCandidate& c : result.candidates) {
    FrameEvaluation::Candidate k{c, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
    if (frame.has_pose) {
      const PoseError err = poseError(c.world_from_camera.matrix(), frame.world_from_camera);
      k.translation_cm = err.translation_m * 100.0;
      k.rotation_deg = err.rotation_deg;
    }
    e.candidates.push_back(k);
  }
  if (result.success && frame.has_pose) {
    const PoseError err = poseError(result.world_from_camera.matrix(), frame.world_from_camera);
    e.translation_cm = err.translation_m * 100.0;
    e.rotation_deg = err.rotation_deg;
    e.nees = poseNees(result.world_from_camera, result.covariance, frame.world_from_camera);
  } else {
    e.translation_cm = e.rotation_deg = std::numeric_limits<double>::infinity();
    e.nees.full = e.nees.position = e.nees.rotation = std::numeric_limits<double>::infinity();
  }
  return e;
}

double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const size_t rank = static_cast<size_t>(std::ceil(std::clamp(p, 0.0, 100.0) / 100.0 * double(values.size())));
  return values[std::min(values.size() - 1, rank == 0 ? 0 : rank - 1)];
}

double median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  if (values.size() % 2) return values[mid];
  const double hi = values[mid];
  const double lo = *std::max_element(values.begin(), values.begin() + mid);
  return 0.5 * (lo + hi);
}

double percentWithin(const std::vector<FrameEvaluation>& frames, double cm, double deg) {
  if (frames.empty()) return 0.0;
  const auto n = std::count_if(frames.begin(), frames.end(), [&](const FrameEvaluation& f) {
    return f.success && f.translation_cm <= cm && f.rotation_deg <= deg;
  });
  return 100.0 * static_cast<double>(n) / static_cast<double>(frames.size());
}

EvaluationSummary summarize(const std::vector<FrameEvaluation>& frames) {
  EvaluationSummary s;
  s.frames = static_cast<int>(frames.size());
  std::vector<double> t, r, prep, desc, forest, ransac, refine, total, keypoint, map, nees, position_nees;
  int inside = 0;
  for (const FrameEvaluation& f : frames) {
    if (f.success && std::isfinite(f.translation_cm)) {
      nees.push_back(f.nees.full);
      position_nees.push_back(f.nees.position);
      inside += f.nees.inside95();
    }
    if (!f.success)
      ++s.frames_without_pose;
    else if (f.translation_cm > kWrongTranslationCm || f.rotation_deg > kWrongRotationDeg)
      ++s.wrong_accepted;
    t.push_back(f.translation_cm);
    r.push_back(f.rotation_deg);
    prep.push_back(f.timings.prepare_ms);
    desc.push_back(f.timings.descriptor_ms);
    forest.push_back(f.timings.forest_ms);
    ransac.push_back(f.timings.ransac_ms);
    refine.push_back(f.timings.refine_ms);
    total.push_back(f.timings.total_ms);
    if (f.keypoint_matches >= 0) keypoint.push_back(f.timings.keypoint_ms);  // where the stage ran
    if (f.map_points >= 0) map.push_back(f.timings.map_ms);                  // where the refinement ran
  }
  s.pct_5cm_5deg = percentWithin(frames, 5.0, 5.0);
  s.pct_2cm_2deg = percentWithin(frames, 2.0, 2.0);
  s.pct_10cm_10deg = percentWithin(frames, 10.0, 10.0);
  s.median_translation_cm = median(t);
  s.median_rotation_deg = median(r);
  s.median_nees = median(nees);
  s.median_position_nees = median(position_nees);
  s.inside_95_pct = nees.empty() ? 0.0 : 100.0 * inside / static_cast<double>(nees.size());
  s.median_timings = {median(prep),   median(desc),  median(forest),   median(ransac),
                      median(refine), median(total), median(keypoint), median(map)};
  return s;
}

}  // namespace btrf
