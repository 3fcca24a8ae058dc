#include "common/report.h"

#include <cmath>
#include <cstdio>

namespace btrf {
namespace report {

void printSummaryRows(const EvaluationSummary& s) {
  const StageTimings& t = s.median_timings;
  std::printf("  within 5 cm / 5 deg     %6.1f %%\n", s.pct_5cm_5deg);
  std::printf("  within 2 cm / 2 deg     %6.1f %%\n", s.pct_2cm_2deg);
  std::printf("  within 10 cm / 10 deg   %6.1f %%\n", s.pct_10cm_10deg);
  std::printf("  median translation      %6.2f cm\n", s.median_translation_cm);
  std::printf("  median rotation         %6.2f deg\n", s.median_rotation_deg);
  std::printf("  frames without pose     %6d\n", s.frames_without_pose);
  std::printf("  wrong poses accepted    %6d  (> 25 cm or 10 deg off)\n", s.wrong_accepted);
  std::printf("  covariance: median NEES %.2f (calibrated 5.35), position %.2f (2.37), %.1f %% inside the 95 %% "
              "ellipsoid\n",
              s.median_nees, s.median_position_nees, s.inside_95_pct);
  std::printf(
      "  median ms per frame     %6.1f  (prepare %.1f, descriptors %.1f, forest %.1f, ransac %.1f, "
      "refine %.1f; keypoint stage %.1f, map refinement %.1f where they ran)\n",
      t.total_ms, t.prepare_ms, t.descriptor_ms, t.forest_ms, t.ransac_ms, t.refine_ms, t.keypoint_ms, t.map_ms);
}

std::string summaryJsonFields(const EvaluationSummary& s, int max_leaves) {
  const StageTimings& t = s.median_timings;
  auto finite = [](double v) { return std::isfinite(v) ? v : -1.0; };
  char buf[1024];
  std::snprintf(buf, sizeof(buf),
                "\"max_leaves\": %d, \"frames\": %d, \"pct_5cm_5deg\": %.3f, \"pct_2cm_2deg\": %.3f, "
                "\"pct_10cm_10deg\": %.3f, \"median_translation_cm\": %.4f, \"median_rotation_deg\": %.4f, "
                "\"frames_without_pose\": %d, \"wrong_accepted\": %d, \"ms_per_frame_median\": %.3f, "
                "\"ms_prepare_median\": %.3f, "
                "\"ms_descriptor_median\": %.3f, \"ms_forest_median\": %.3f, \"ms_ransac_median\": %.3f, "
                "\"ms_refine_median\": %.3f, \"median_nees\": %.4f, \"median_position_nees\": %.4f, "
                "\"inside_95_pct\": %.3f, \"ms_keypoint_median\": %.3f, \"ms_map_median\": %.3f",
                max_leaves, s.frames, s.pct_5cm_5deg, s.pct_2cm_2deg, s.pct_10cm_10deg, finite(s.median_translation_cm),
                finite(s.median_rotation_deg), s.frames_without_pose, s.wrong_accepted, t.total_ms, t.prepare_ms,
                t.descriptor_ms, t.forest_ms, t.ransac_ms, t.refine_ms, finite(s.median_nees),
                finite(s.median_position_nees), s.inside_95_pct, t.keypoint_ms, t.map_ms);
  return buf;
}

}  // namespace report
}  // namespace btrf
