#pragma once
// The options table's rows as command-line flags: --num-pixels for ~num_pixels, and so on (same names as the
// ROS parameters, '-' for '_'), plus the tools' older short names (--pixels, --hypotheses, ...) as aliases.
#include <set>
#include <string>

#include "btrf/pipeline/options_table.h"
#include "common/cli.h"

namespace btrf {
namespace cli {

// Flag names without dashes: every row of the table and every alias.
std::set<std::string> optionFlagNames();
// Writes the flags that are given into *options for a model of `kind` and validates; a flag of the other
// pipeline is an error naming it ("--num-pixels does not apply to an RGB model").
// skip: flags a tool reads otherwise (btrf_benchmark's --threads is a list).
void applyOptionFlags(const Flags& flags, ModelKind kind, PipelineOptions* options,
                      const std::set<std::string>& skip = {});
// Help lines: one per row, with its default, unit and documentation.
std::string optionFlagsHelp();

}  // namespace cli
}  // namespace btrf
