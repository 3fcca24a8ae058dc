// dynamic_reconfigure (cfg/Relocalizer.cfg) against the options table: the cfg's knobs are the table's runtime
// rows (and max_rate_hz), with the structs' defaults and the table's ranges; toConfig/applyConfig round-trip,
// reject bad values, and every runtime knob counts as a change. No master needed.
#include <gtest/gtest.h>

#include <map>

#include <btrf_relocalization/RelocalizerConfig.h>
#include <dynamic_reconfigure/Config.h>

#include "btrf/error.h"
#include "btrf/pipeline/options_table.h"
#include "btrf/ros/node_options.h"

namespace btrf {
namespace ros {
namespace {

using Config = btrf_relocalization::RelocalizerConfig;

// name -> value of every numeric knob of a config.
std::map<std::string, double> knobs(const Config& c) {
  dynamic_reconfigure::Config msg;
  c.__toMessage__(msg);
  std::map<std::string, double> out;
  for (const auto& p : msg.ints) out[p.name] = p.value;
  for (const auto& p : msg.doubles) out[p.name] = p.value;
  EXPECT_TRUE(msg.bools.empty() && msg.strs.empty()) << "only numeric knobs are mapped onto the table";
  return out;
}

double asStored(const OptionSpec& spec, double v) {  // the member's precision
  return spec.type == OptionType::kFloat ? static_cast<float>(v) : v;
}

TEST(ReconfigureDefaults, TheCfgIsTheTablesRuntimeRows) {
  const std::map<std::string, double> d = knobs(Config::__getDefault__()), lo = knobs(Config::__getMin__()),
                                       hi = knobs(Config::__getMax__());
  const PipelineOptions defaults;
  size_t runtime = 0;
  for (const OptionSpec& spec : optionsTable()) {
    if (!spec.runtime) {
      EXPECT_EQ(d.count(spec.name), 0u) << spec.name << " is in the cfg but not a runtime row";
      continue;
    }
    ++runtime;
    ASSERT_EQ(d.count(spec.name), 1u) << spec.name << " is a runtime row but not in cfg/Relocalizer.cfg";
    EXPECT_EQ(asStored(spec, d.at(spec.name)), numericValue(spec, defaults)) << spec.name;
    EXPECT_EQ(lo.at(spec.name), spec.min) << spec.name;
    EXPECT_EQ(hi.at(spec.name), spec.max) << spec.name;
  }
  EXPECT_EQ(d.size(), runtime + 1) << "the cfg has knobs that are neither table rows nor max_rate_hz";
  EXPECT_DOUBLE_EQ(d.at("max_rate_hz"), NodeOptions{}.max_rate_hz);
}

TEST(ReconfigureDefaults, ToConfigOfTheDefaultsIsTheDefault) {
  const std::map<std::string, double> d = knobs(Config::__getDefault__());
  const std::map<std::string, double> c = knobs(toConfig(NodeOptions(), PipelineOptions()));
  EXPECT_EQ(c, d);
}

TEST(ReconfigureDefaults, TheRangesLimitsPassValidation) {
  // The server clamps to the cfg's ranges: the limits themselves must pass validate().
  NodeOptions node;
  PipelineOptions pipeline;
  EXPECT_NO_THROW(applyConfig(Config::__getMin__(), &node, &pipeline));
  EXPECT_NO_THROW(applyConfig(Config::__getMax__(), &node, &pipeline));
}

TEST(ReconfigureDefaults, ApplyConfigSetsTheKnobsOfBothPipelinesAndRejectsBadValues) {
  NodeOptions node;
  PipelineOptions pipeline;
  Config c = Config::__getDefault__();
  c.max_leaves = 8;
  c.min_inliers = 50;
  c.max_rate_hz = 2.0;
  c.rgb_num_hypotheses = 128;
  c.rgb_min_inliers = 12;
  c.reprojection_threshold_px = 4.0;
  applyConfig(c, &node, &pipeline);
  EXPECT_EQ(pipeline.rgbd.prediction.max_leaves, 8);
  EXPECT_EQ(pipeline.rgbd.min_inliers, 50);
  EXPECT_EQ(pipeline.rgb.ransac.num_hypotheses, 128);
  EXPECT_EQ(pipeline.rgb.min_inliers, 12);
  EXPECT_EQ(pipeline.rgb.pnp.reprojection_threshold_px, 4.0);
  EXPECT_EQ(pipeline.rgb.prediction.max_leaves, 16);  // the RGB N_max is its own knob
  EXPECT_DOUBLE_EQ(node.max_rate_hz, 2.0);
  EXPECT_EQ(toConfig(node, pipeline).max_leaves, 8);
  EXPECT_EQ(toConfig(node, pipeline).rgb_min_inliers, 12);

  Config bad = c;
  bad.max_leaves = 4;
  bad.min_inliers = 2;  // the core needs at least 3
  EXPECT_THROW(applyConfig(bad, &node, &pipeline), Error);
  EXPECT_EQ(pipeline.rgbd.prediction.max_leaves, 8);  // unchanged, all or nothing
  EXPECT_EQ(pipeline.rgbd.min_inliers, 50);
  bad = c;
  bad.inlier_threshold_m = 0.0;
  EXPECT_THROW(applyConfig(bad, &node, &pipeline), Error);
  bad = c;
  bad.rgb_min_inliers = 3;  // PnP needs at least 4
  EXPECT_THROW(applyConfig(bad, &node, &pipeline), Error);
  bad = c;
  bad.max_rate_hz = -1.0;
  EXPECT_THROW(applyConfig(bad, &node, &pipeline), Error);
  EXPECT_DOUBLE_EQ(node.max_rate_hz, 2.0);
}

TEST(ReconfigureDefaults, EveryRuntimeKnobCountsAsAChange) {
  // A knob that toConfig/applyConfig carry but the change test ignored would be silently dropped.
  const NodeOptions node;
  const PipelineOptions base;
  for (const OptionSpec& spec : optionsTable()) {
    if (!spec.runtime) continue;
    PipelineOptions changed = base;
    const double v = numericValue(spec, base);
    setNumeric(spec, v < spec.max ? std::min(spec.max, v + 1.0) : spec.min, &changed);
    EXPECT_FALSE(sameKnobs(node, changed, node, base)) << spec.name;
    NodeOptions n2;
    PipelineOptions p2;
    applyConfig(toConfig(node, changed), &n2, &p2);
    EXPECT_EQ(numericValue(spec, p2), numericValue(spec, changed)) << spec.name << " does not round-trip";
  }
  NodeOptions faster;
  faster.max_rate_hz = 5.0;
  EXPECT_FALSE(sameKnobs(faster, base, node, base));
  EXPECT_TRUE(sameKnobs(node, base, node, base));
}

}  // namespace
}  // namespace ros
}  // namespace btrf
