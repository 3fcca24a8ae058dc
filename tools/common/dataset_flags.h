#pragma once
// Flags shared by the tools that read a dataset.
#include <cstdio>
#include <set>
#include <string>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "common/cli.h"

namespace btrf {
namespace cli {

inline const std::set<std::string>& datasetFlagNames() {
  static const std::set<std::string> names = {"dataset", "format", "split", "fx", "fy", "cx", "cy", "register-depth"};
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
  if (flags.has("register-depth")) {
    const std::string v = flags.str("register-depth");
    double t[3];
    char tail = 0;
    if (std::sscanf(v.c_str(), "%lf,%lf,%lf%c", &t[0], &t[1], &t[2], &tail) != 3)
      throw Error("--register-depth: expected TX,TY,TZ in metres (e.g. -0.033,-0.002,0), got '" + v + "'");
    o.register_depth = Eigen::Vector3d(t[0], t[1], t[2]);
  }
  return o;
}

inline const char* datasetFlagsHelp() {
  return "  --dataset DIR        dataset folder (7-Scenes, flat folder, 12-Scenes, TUM or Cambridge; detected)\n"
         "  --format NAME        auto | 7scenes | flat | 12scenes | tum | cambridge (default auto)\n"
         "  --split FILE         frames or sequences to use (default: every frame of DIR)\n"
         "  --fx --fy --cx --cy  override the dataset's intrinsics (pixels)\n"
         "  --register-depth TX,TY,TZ  the depth is not registered to colour (7-Scenes): a point's colour-camera\n"
         "                       coordinates are its depth-camera ones + (TX, TY, TZ) metres (btrf_register_depth\n"
         "                       estimates them); --fx --fy --cx --cy are the colour camera's intrinsics, the\n"
         "                       dataset's the depth camera's; depth is warped into the colour camera (of the depth\n"
         "                       image's size) and the poses moved to it (default: depth used as registered)\n";
}

}  // namespace cli
}  // namespace btrf
