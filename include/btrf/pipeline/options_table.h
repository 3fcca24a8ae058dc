#pragma once
// The options table: every knob of the pipelines once, with its name (the ROS parameter; the CLI flag is the
// same with '-' for '_'), type, range, unit, whether it can change at run time (dynamic_reconfigure) and one
// line of documentation. Defaults are not written here: they are the option structs' in-class values
// (PipelineOptions{}), read through the table. The ROS parameter reader, dynamic_reconfigure's toConfig /
// applyConfig and change test, the log line, the tools' flags and the docs' parameter table all come from it
// (tests check cfg/Relocalizer.cfg, config/relocalizer.yaml and docs/ros.md against it).
// To add a knob: a member with its default in the options struct, one row in src/pipeline/options_table.cpp
// (and in cfg/Relocalizer.cfg when it is a runtime knob).
#include <string>
#include <variant>
#include <vector>

#include "btrf/pipeline/options.h"
#include "btrf/pipeline/relocalizer.h"

namespace btrf {

enum class OptionType { kInt, kUint, kDouble, kFloat, kDoubleList };

// Which pipeline's member a row writes (kBoth: one knob for both, e.g. threads).
enum class OptionScope { kRgbd, kRgb, kBoth };

// A member of PipelineOptions, reached from the whole value.
using OptionField = std::variant<std::monostate, int& (*)(PipelineOptions&), uint64_t& (*)(PipelineOptions&),
                                 double& (*)(PipelineOptions&), float& (*)(PipelineOptions&),
                                 std::vector<double>& (*)(PipelineOptions&)>;

struct OptionSpec {
  const char* name;  // ROS parameter and dynamic_reconfigure name
  OptionType type;
  OptionScope scope;
  bool runtime;  // changeable through dynamic_reconfigure (cfg/Relocalizer.cfg has it with this range)
  double min, max;
  const char* unit;
  const char* doc;
  OptionField rgbd;  // the RGB-D member (kRgbd, kBoth)
  OptionField rgb;   // the RGB-only member (kRgb, kBoth)

  bool appliesTo(ModelKind kind) const;
  std::string flag() const;      // "--num-pixels"
  const char* typeName() const;  // "int", "double", "double[]"
};

const std::vector<OptionSpec>& optionsTable();
const OptionSpec* findOption(const std::string& name);  // null when there is none

// Read and write through a row. Numbers of any numeric type travel as double (integers exactly); a value that is
// not an integer where one is wanted, or negative for kUint, throws btrf::Error naming the option. The options
// are not validated here: call PipelineOptions::validate() after writing.
double numericValue(const OptionSpec& spec, const PipelineOptions& options);
void setNumeric(const OptionSpec& spec, double value, PipelineOptions* options);
std::vector<double> listValue(const OptionSpec& spec, const PipelineOptions& options);
void setList(const OptionSpec& spec, const std::vector<double>& value, PipelineOptions* options);
std::string formatValue(const OptionSpec& spec, const PipelineOptions& options);  // "16", "0.1", "[0.05, 0.02]"

// True when every row (runtime_only: every runtime row) has the same value in a and b.
bool sameOptions(const PipelineOptions& a, const PipelineOptions& b, bool runtime_only);
// "num_pixels 5000, max_leaves 16, ..." over the rows that apply to a model kind: the log line.
std::string describeOptions(const PipelineOptions& options, ModelKind kind);

}  // namespace btrf
