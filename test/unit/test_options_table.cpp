// The options table (btrf/pipeline/options_table.h): rows are unique and reach their members, values travel
// through it exactly, the change test sees every row, and the parameter tables of docs/ros.md are the table's
// (between the "options table" markers; the expected text is written to the build folder when they differ).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <type_traits>
#include <variant>

#include "btrf/error.h"
#include "btrf/learning/live_learning_options.h"
#include "btrf/pipeline/options_table.h"

namespace btrf {
namespace {

TEST(OptionsTable, NamesAreUniqueAndEveryRowReachesItsPipeline) {
  std::set<std::string> names;
  for (const OptionSpec& s : optionsTable()) {
    EXPECT_TRUE(names.insert(s.name).second) << s.name << " twice";
    EXPECT_NE(std::string(s.doc), "") << s.name;
    EXPECT_LE(s.min, s.max) << s.name;
    const bool rgbd = !std::holds_alternative<std::monostate>(s.rgbd), rgb = !std::holds_alternative<std::monostate>(s.rgb);
    EXPECT_EQ(rgbd, s.scope != OptionScope::kRgb) << s.name;
    EXPECT_EQ(rgb, s.scope != OptionScope::kRgbd) << s.name;
    EXPECT_EQ(s.flag().find('_'), std::string::npos) << s.flag();
  }
  EXPECT_EQ(findOption("num_pixels")->flag(), "--num-pixels");
  EXPECT_EQ(findOption("no_such_knob"), nullptr);
}

TEST(OptionsTable, WritesReachTheMembersAndNothingElse) {
  PipelineOptions o;
  setNumeric(*findOption("num_hypotheses"), 77, &o);
  EXPECT_EQ(o.rgbd.ransac.num_hypotheses, 77);
  EXPECT_EQ(o.rgb.ransac.num_hypotheses, RgbRelocalizerOptions{}.ransac.num_hypotheses);  // not derived
  setNumeric(*findOption("rgb_min_inliers"), 9, &o);
  EXPECT_EQ(o.rgb.min_inliers, 9);
  EXPECT_EQ(o.rgbd.min_inliers, RgbdRelocalizerOptions{}.min_inliers);
  setNumeric(*findOption("threads"), 3, &o);  // one knob for both
  EXPECT_EQ(o.rgbd.threads, 3);
  EXPECT_EQ(o.rgb.threads, 3);
  setList(*findOption("refine_thresholds_m"), {0.05, 0.02}, &o);
  EXPECT_EQ(o.rgbd.refine_thresholds_m, (std::vector<double>{0.05, 0.02}));
  EXPECT_EQ(formatValue(*findOption("refine_thresholds_m"), o), "[0.05, 0.02]");
  setNumeric(*findOption("ransac_seed"), 123456789, &o);
  EXPECT_EQ(o.rgbd.ransac.seed, 123456789u);
  EXPECT_THROW(setNumeric(*findOption("num_pixels"), 2.5, &o), Error);  // not an integer
  EXPECT_THROW(setNumeric(*findOption("seed"), -1, &o), Error);
  EXPECT_THROW(setNumeric(*findOption("max_margin"), std::nan(""), &o), Error);
  EXPECT_THROW(setNumeric(*findOption("refine_thresholds_m"), 1, &o), Error);
}

TEST(OptionsTable, EveryRowCountsAsAChangeAndRoundTrips) {
  const PipelineOptions base;
  EXPECT_TRUE(sameOptions(base, base, false));
  for (const OptionSpec& s : optionsTable()) {
    PipelineOptions changed = base;
    if (s.type == OptionType::kDoubleList) {
      setList(s, {0.01}, &changed);
    } else {
      const double v = numericValue(s, base);
      setNumeric(s, v < s.max ? v + 1.0 : s.min, &changed);
    }
    EXPECT_FALSE(sameOptions(base, changed, false)) << s.name;
    EXPECT_EQ(sameOptions(base, changed, true), !s.runtime) << s.name;
  }
}

TEST(OptionsTable, TheDefaultsAreValidAndTheLogLineNamesEachRowOfAPipeline) {
  const PipelineOptions o;
  EXPECT_NO_THROW(o.validate());
  const std::string rgbd = describeOptions(o, ModelKind::kRgbd), rgb = describeOptions(o, ModelKind::kRgb);
  EXPECT_NE(rgbd.find("num_pixels 3000"), std::string::npos) << rgbd;
  EXPECT_EQ(rgbd.find("rgb_min_inliers"), std::string::npos) << rgbd;
  EXPECT_NE(rgb.find("rgb_min_inliers 20"), std::string::npos) << rgb;
  EXPECT_NE(rgb.find("threads 0"), std::string::npos) << rgb;
  EXPECT_EQ(rgb.find("num_pixels"), std::string::npos) << rgb;
}

// The two parameter tables of docs/ros.md as the options table makes them.
std::string expectedDocs() {
  const PipelineOptions d;
  std::ostringstream out;
  out << "| parameter | type | default | unit | |\n|---|---|---|---|---|\n";
  for (const OptionSpec& s : optionsTable()) {
    const std::string v = formatValue(s, d);
    out << "| `" << s.name << "` | " << s.typeName() << " | " << (s.type == OptionType::kDoubleList ? "`" + v + "`" : v)
        << " | " << s.unit << " | " << s.doc << " |\n";
  }
  out << "\nAt run time (dynamic_reconfigure):\n\n| parameter | type | range | default |\n|---|---|---|---|\n";
  for (const OptionSpec& s : optionsTable())
    if (s.runtime)
      out << "| `" << s.name << "` | " << s.typeName() << " | " << s.min << ".." << s.max << " | " << formatValue(s, d)
          << " |\n";
  return out.str();
}

// docs/ros.md between "<!-- NAME: begin (test/unit/test_options_table.cpp checks it) -->" and "<!-- NAME: end -->"
// must be `expected`; else the test fails and writes what it expected to FILE in its working folder.
void expectDocsBlock(const std::string& name, const std::string& expected, const std::string& file,
                     const std::string& what) {
  const std::string path = std::string(BTRF_SOURCE_DIR) + "/docs/ros.md";
  std::ifstream in(path);
  ASSERT_TRUE(in) << "cannot read " << path;
  std::stringstream all;
  all << in.rdbuf();
  const std::string text = all.str();
  const std::string begin = "<!-- " + name + ": begin (test/unit/test_options_table.cpp checks it) -->\n";
  const std::string end = "<!-- " + name + ": end -->";
  const size_t a = text.find(begin), b = text.find(end);
  ASSERT_NE(a, std::string::npos) << path << " lacks the marker " << begin;
  ASSERT_NE(b, std::string::npos) << path << " lacks the marker " << end;
  if (text.substr(a + begin.size(), b - a - begin.size()) != expected) {
    std::ofstream(file) << expected;
    ADD_FAILURE() << "docs/ros.md's " << what << " differ from the table; the expected text is in " << file
                  << " of the test's working folder:\n"
                  << expected;
  }
}

TEST(OptionsTable, DocsParameterTablesAreTheTables) {
  expectDocsBlock("options table", expectedDocs(), "options_table.md", "pipeline parameters");
}

std::string expectedLearningDocs() {
  const LiveLearningOptions d;
  std::ostringstream out;
  out << "| parameter | type | default | unit | |\n|---|---|---|---|---|\n";
  for (const LearningOptionSpec& s : learningOptionsTable())
    out << "| `" << s.name << "` | " << s.typeName() << " | " << s.format(d) << " | " << s.unit << " | " << s.doc
        << " |\n";
  return out.str();
}

TEST(OptionsTable, DocsLearningParametersAreTheLearnersTable) {
  expectDocsBlock("learning options table", expectedLearningDocs(), "learning_options_table.md",
                  "learning parameters");
}

TEST(OptionsTable, LearnersRowsReachTheirFieldsAndNamesAreUnique) {
  std::set<std::string> names;
  for (const LearningOptionSpec& spec : learningOptionsTable()) {
    EXPECT_TRUE(names.insert(spec.name).second) << spec.name << " twice";
    EXPECT_EQ(std::string(spec.name).rfind("learn_", 0), 0u) << spec.name;
    EXPECT_EQ(findOption(spec.name), nullptr) << spec.name << " is a pipeline row too";
    // Changing this row's field changes this row's value and no other row's.
    LiveLearningOptions changed;
    std::visit(
        [&](auto get) {
          auto& v = get(changed);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, bool>)
            v = !v;
          else
            v = v + 3;
        },
        spec.field);
    const LiveLearningOptions d;
    for (const LearningOptionSpec& other : learningOptionsTable())
      EXPECT_EQ(other.format(changed) != other.format(d), &other == &spec) << spec.name << " -> " << other.name;
    EXPECT_FALSE(sameLearningOptions(changed, d)) << spec.name;
  }
  EXPECT_EQ(names.size(), 20u) << "every field of LiveLearningOptions has a row";
  EXPECT_NE(describeLearningOptions(LiveLearningOptions{}).find("learn_retrain_pixels 1000"), std::string::npos);
}

}  // namespace
}  // namespace btrf
