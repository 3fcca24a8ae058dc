#pragma once
// The accuracy table and JSON fields shared by btrf_evaluate and btrf_evaluate_bag.
#include <string>

#include "btrf/pipeline/evaluation.h"

namespace btrf {
namespace report {

// Prints the rows of the table (% within 5/2/10, medians, frames without pose, stage medians) to stdout.
void printSummaryRows(const EvaluationSummary& s);

// The JSON members (no braces) every evaluation writes: max_leaves, frames, pct_5cm_5deg, pct_2cm_2deg,
// pct_10cm_10deg, median_translation_cm, median_rotation_deg (-1 when infinite), frames_without_pose,
// ms_per_frame_median and the stage medians.
std::string summaryJsonFields(const EvaluationSummary& s, int max_leaves);

}  // namespace report
}  // namespace btrf
