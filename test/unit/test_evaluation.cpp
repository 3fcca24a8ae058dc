// Tests of the accuracy summary (include/btrf/pipeline/evaluation.h): the field's figures and the wrong poses
// accepted (given, but more than 25 cm or 10 degrees off).
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "btrf/pipeline/evaluation.h"

namespace {

btrf::FrameEvaluation frame(bool success, double cm, double deg) {
  btrf::FrameEvaluation f;
  f.success = success;
  f.translation_cm = success ? cm : std::numeric_limits<double>::infinity();
  f.rotation_deg = success ? deg : std::numeric_limits<double>::infinity();
  return f;
}

TEST(Evaluation, SummaryCountsWrongPosesAcceptedApartFromFramesWithoutPose) {
  const std::vector<btrf::FrameEvaluation> frames = {
      frame(true, 1.0, 0.5),    // good
      frame(true, 30.0, 1.0),   // wrong: 30 cm
      frame(true, 12.0, 3.0),   // poor, not wrong
      frame(true, 2.0, 11.0),   // wrong: 11 deg
      frame(true, 25.0, 10.0),  // on the bound: not wrong
      frame(false, 0, 0),       // no pose: not wrong
  };
  const btrf::EvaluationSummary s = btrf::summarize(frames);
  EXPECT_EQ(s.frames, 6);
  EXPECT_EQ(s.frames_without_pose, 1);
  EXPECT_EQ(s.wrong_accepted, 2);
  EXPECT_NEAR(s.pct_5cm_5deg, 100.0 / 6, 1e-9);
  EXPECT_EQ(btrf::summarize({}).wrong_accepted, 0);
}

}  // namespace

// Nearest rank: the smallest value with at least p % of the values at or below it (btrf_train's acceptance bars
// and btrf_evaluate_bag's latency percentile).
TEST(Evaluation, PercentileIsTheNearestRank) {
  std::vector<double> v;
  for (int i = 20; i >= 1; --i) v.push_back(i);  // 1..20, unsorted
  EXPECT_EQ(btrf::percentile(v, 5), 1.0);
  EXPECT_EQ(btrf::percentile(v, 5.1), 2.0);
  EXPECT_EQ(btrf::percentile(v, 50), 10.0);
  EXPECT_EQ(btrf::percentile(v, 95), 19.0);
  EXPECT_EQ(btrf::percentile(v, 100), 20.0);
  EXPECT_EQ(btrf::percentile(v, 0), 1.0);
  EXPECT_EQ(btrf::percentile({}, 50), 0.0);
  EXPECT_EQ(btrf::percentile({7.0}, 95), 7.0);
}
