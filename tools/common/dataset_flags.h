#pragma once
// Flags shared by the tools that read a dataset.
#include <set>
#include <string>

#include "btrf/dataset/dataset.h"
#include "common/cli.h"

namespace btrf {
namespace cli {

inline const std::set<std::string>& datasetFlagNames() {
  static const std::set<std::string> names = {"dataset", "format", "split", "fx", "fy", "cx", "cy"};
  return names;
}

inline DatasetOptions datasetOptions(const Flags& flags) {
  DatasetOptions o;
  o.format = parseDatasetFormat(flags.str("format", "auto"));
  o.split_file = flags.str("split");
  if (flags.has("fx")) o.intrinsics.fx = flags.number("fx", 0);
  if (flags.has("fy")) o.intrinsics.fy = flags.number("fy", 0);
  if (flags.has("cx")) o.intrinsics.cx = flags.number("cx", 0);
  if (flags.has("cy")) o.intrinsics.cy = flags.number("cy", 0);
  return o;
}

inline const char* datasetFlagsHelp() {
  return "  --dataset DIR        dataset folder (7-Scenes, flat folder, 12-Scenes, TUM or Cambridge; detected)\n"
         "  --format NAME        auto | 7scenes | flat | 12scenes | tum | cambridge (default auto)\n"
         "  --split FILE         frames or sequences to use (default: every frame of DIR)\n"
         "  --fx --fy --cx --cy  override the dataset's intrinsics (pixels)\n";
}

}  // namespace cli
}  // namespace btrf
