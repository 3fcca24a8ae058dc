// dynamic_reconfigure (cfg/Relocalizer.cfg) against the core: the generated defaults are the core structs'
// defaults, field by field, and lie within the cfg's ranges; toConfig/applyConfig round-trip and reject bad
// values. No master needed.
#include <gtest/gtest.h>

#include <btrf_relocalization/RelocalizerConfig.h>

#include "btrf/error.h"
#include "btrf/ros/node_options.h"

namespace btrf {
namespace ros {
namespace {

using Config = btrf_relocalization::RelocalizerConfig;

TEST(ReconfigureDefaults, EqualTheCoreDefaults) {
  const Config d = Config::__getDefault__();
  const RelocalizerOptions core;
  const PredictionOptions prediction;
  const PreemptiveRansacOptions ransac;
  const KabschEstimatorOptions kabsch;
  const NodeOptions node;
  EXPECT_EQ(d.max_leaves, prediction.max_leaves);
  EXPECT_EQ(d.max_leaves, core.prediction.max_leaves);
  EXPECT_EQ(static_cast<float>(d.descriptor_dc_weight), prediction.descriptor_dc_weight);
  EXPECT_EQ(static_cast<float>(d.max_margin), prediction.max_margin);
  EXPECT_EQ(d.num_hypotheses, ransac.num_hypotheses);
  EXPECT_EQ(d.batch_size, ransac.batch_size);
  EXPECT_EQ(d.refine_iterations, ransac.refine_iterations);
  EXPECT_DOUBLE_EQ(d.inlier_threshold_m, kabsch.inlier_threshold_m);
  EXPECT_DOUBLE_EQ(d.rigidity_tolerance_m, kabsch.rigidity_tolerance_m);
  EXPECT_EQ(d.min_inliers, core.min_inliers);
  EXPECT_DOUBLE_EQ(d.min_inlier_ratio, core.min_inlier_ratio);
  EXPECT_DOUBLE_EQ(d.max_rate_hz, node.max_rate_hz);
}

TEST(ReconfigureDefaults, ToConfigOfTheDefaultsIsTheDefault) {
  const Config d = Config::__getDefault__();
  const Config c = toConfig(NodeOptions(), RelocalizerOptions());
  EXPECT_EQ(c.max_leaves, d.max_leaves);
  EXPECT_EQ(c.descriptor_dc_weight, d.descriptor_dc_weight);
  EXPECT_EQ(c.max_margin, d.max_margin);
  EXPECT_EQ(c.num_hypotheses, d.num_hypotheses);
  EXPECT_EQ(c.batch_size, d.batch_size);
  EXPECT_EQ(c.refine_iterations, d.refine_iterations);
  EXPECT_EQ(c.inlier_threshold_m, d.inlier_threshold_m);
  EXPECT_EQ(c.rigidity_tolerance_m, d.rigidity_tolerance_m);
  EXPECT_EQ(c.min_inliers, d.min_inliers);
  EXPECT_EQ(c.min_inlier_ratio, d.min_inlier_ratio);
  EXPECT_EQ(c.max_rate_hz, d.max_rate_hz);
}

TEST(ReconfigureDefaults, RangesAllowTheDefaults) {
  const Config d = Config::__getDefault__();
  const Config lo = Config::__getMin__();
  const Config hi = Config::__getMax__();
  const auto within = [](double v, double a, double b) { return a <= v && v <= b; };
  EXPECT_TRUE(within(d.max_leaves, lo.max_leaves, hi.max_leaves));
  EXPECT_EQ(lo.max_leaves, 1);
  EXPECT_EQ(hi.max_leaves, 256);
  EXPECT_TRUE(within(d.descriptor_dc_weight, lo.descriptor_dc_weight, hi.descriptor_dc_weight));
  EXPECT_TRUE(within(d.num_hypotheses, lo.num_hypotheses, hi.num_hypotheses));
  EXPECT_TRUE(within(d.batch_size, lo.batch_size, hi.batch_size));
  EXPECT_TRUE(within(d.refine_iterations, lo.refine_iterations, hi.refine_iterations));
  EXPECT_TRUE(within(d.inlier_threshold_m, lo.inlier_threshold_m, hi.inlier_threshold_m));
  EXPECT_TRUE(within(d.rigidity_tolerance_m, lo.rigidity_tolerance_m, hi.rigidity_tolerance_m));
  EXPECT_TRUE(within(d.min_inliers, lo.min_inliers, hi.min_inliers));
  EXPECT_TRUE(within(d.min_inlier_ratio, lo.min_inlier_ratio, hi.min_inlier_ratio));
  EXPECT_TRUE(within(d.max_rate_hz, lo.max_rate_hz, hi.max_rate_hz));
  // The minima themselves pass the core's validate(): the server's clamping never yields a value it rejects.
  NodeOptions node;
  RelocalizerOptions core;
  EXPECT_NO_THROW(applyConfig(lo, &node, &core));
  EXPECT_NO_THROW(applyConfig(hi, &node, &core));
}

TEST(ReconfigureDefaults, ApplyConfigSetsTheKnobsAndRejectsBadValues) {
  NodeOptions node;
  RelocalizerOptions core;
  Config c = Config::__getDefault__();
  c.max_leaves = 8;
  c.min_inliers = 50;
  c.max_rate_hz = 2.0;
  applyConfig(c, &node, &core);
  EXPECT_EQ(core.prediction.max_leaves, 8);
  EXPECT_EQ(core.min_inliers, 50);
  EXPECT_DOUBLE_EQ(node.max_rate_hz, 2.0);
  EXPECT_EQ(toConfig(node, core).max_leaves, 8);

  Config bad = c;
  bad.max_leaves = 4;
  bad.min_inliers = 2;  // the core needs at least 3
  EXPECT_THROW(applyConfig(bad, &node, &core), Error);
  EXPECT_EQ(core.prediction.max_leaves, 8);  // unchanged, all or nothing
  EXPECT_EQ(core.min_inliers, 50);
  bad = c;
  bad.inlier_threshold_m = 0.0;
  EXPECT_THROW(applyConfig(bad, &node, &core), Error);
  bad = c;
  bad.max_rate_hz = -1.0;
  EXPECT_THROW(applyConfig(bad, &node, &core), Error);
  EXPECT_DOUBLE_EQ(node.max_rate_hz, 2.0);
}

}  // namespace
}  // namespace ros
}  // namespace btrf
