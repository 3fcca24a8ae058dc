#pragma once
// Flags shared by the tools that read a dataset.
#include <cmath>
#include <cstdio>
#include <optional>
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

// --register-depth: auto (the default: btrf_train estimates it, the tools that read a model take the model's),
// none (depth used as registered), or TX,TY,TZ (given).
enum class RegistrationChoice { kAuto, kNone, kGiven };

inline RegistrationChoice registrationChoice(const Flags& flags, Eigen::Vector3d* given = nullptr) {
  if (!flags.has("register-depth")) return RegistrationChoice::kAuto;
  const std::string v = flags.str("register-depth");
  if (v == "auto") return RegistrationChoice::kAuto;
  if (v == "none") return RegistrationChoice::kNone;
  double t[3];
  char tail = 0;
  if (std::sscanf(v.c_str(), "%lf,%lf,%lf%c", &t[0], &t[1], &t[2], &tail) != 3)
    throw Error("--register-depth: expected auto, none or TX,TY,TZ in metres (e.g. -0.033,-0.002,0), got '" + v + "'");
  if (given) *given = Eigen::Vector3d(t[0], t[1], t[2]);
  return RegistrationChoice::kGiven;
}

// The dataset options of the flags; --register-depth only when given as TX,TY,TZ.
inline DatasetOptions datasetOptions(const Flags& flags) {
  DatasetOptions o;
  o.format = parseDatasetFormat(flags.str("format", "auto"));
  o.split_file = flags.str("split");
  if (flags.has("fx")) o.intrinsics.fx = flags.number("fx", 0);
  if (flags.has("fy")) o.intrinsics.fy = flags.number("fy", 0);
  if (flags.has("cx")) o.intrinsics.cx = flags.number("cx", 0);
  if (flags.has("cy")) o.intrinsics.cy = flags.number("cy", 0);
  Eigen::Vector3d t;
  if (registrationChoice(flags, &t) == RegistrationChoice::kGiven) o.register_depth = t;
  return o;
}

// The dataset options of a tool that runs a model on a dataset: with --register-depth auto (the default) and a
// model trained on registered depth (btrf_train's estimate), the dataset's depth is registered the same way and
// its colour camera is the model's (each of --fx --fy --cx --cy given overrides its value); a line on stdout says so.
inline DatasetOptions datasetOptionsForModel(const Flags& flags, const std::optional<DepthRegistration>& model,
                                             const char* tool) {
  DatasetOptions o = datasetOptions(flags);
  if (!model || registrationChoice(flags) != RegistrationChoice::kAuto) return o;
  o.register_depth = model->colour_from_depth;
  // Each colour intrinsic not given is the model's (not the dataset's: those are the depth camera's).
  if (!flags.has("fx")) o.intrinsics.fx = model->colour_camera.fx;
  if (!flags.has("fy")) o.intrinsics.fy = model->colour_camera.fy;
  if (!flags.has("cx")) o.intrinsics.cx = model->colour_camera.cx;
  if (!flags.has("cy")) o.intrinsics.cy = model->colour_camera.cy;
  const Eigen::Vector3d& t = model->colour_from_depth;
  std::printf(
      "%s: depth registered to colour as the model's training frames were: colour fx %.1f, colour-from-depth "
      "%.3f,%.3f,%.3f m (--register-depth none: read at the same pixel)\n",
      tool, o.intrinsics.fx.value_or(model->colour_camera.fx), t.x(), t.y(), t.z());
  return o;
}

// Warns when the dataset's depth camera is not the one the model's registration was estimated for.
inline void checkDepthCamera(const Dataset& dataset, const std::optional<DepthRegistration>& model, const char* tool) {
  if (!model || !dataset.registration) return;
  const CameraModel& a = dataset.registration->depth_camera;
  const CameraModel& b = model->depth_camera;
  if (std::abs(a.fx - b.fx) > 0.01 * b.fx || std::abs(a.cx - b.cx) > 2.0 || std::abs(a.cy - b.cy) > 2.0 ||
      a.width != b.width || a.height != b.height)
    std::fprintf(
        stderr,
        "%s: warning: the dataset's depth camera (fx %.1f, cx %.1f, cy %.1f, %dx%d) is not the one the model's "
        "registration was estimated for (fx %.1f, cx %.1f, cy %.1f, %dx%d)\n",
        tool, a.fx, a.cx, a.cy, a.width, a.height, b.fx, b.cx, b.cy, b.width, b.height);
}

// openDataset with datasetOptionsForModel, and checkDepthCamera on what it opened; *used (if given) receives the
// options, to open another split of the same dataset the same way.
inline Dataset openDatasetForModel(const std::string& dir, const Flags& flags,
                                   const std::optional<DepthRegistration>& model, const char* tool,
                                   DatasetOptions* used = nullptr) {
  const DatasetOptions options = datasetOptionsForModel(flags, model, tool);
  if (used) *used = options;
  Dataset dataset = openDataset(dir, options);
  checkDepthCamera(dataset, model, tool);
  return dataset;
}

inline const char* datasetFlagsHelp() {
  return "  --dataset DIR        dataset folder (7-Scenes, flat folder, 12-Scenes, TUM or Cambridge; detected)\n"
         "  --format NAME        auto | 7scenes | flat | 12scenes | tum | cambridge (default auto)\n"
         "  --split FILE         frames or sequences to use (default: every frame of DIR)\n"
         "  --fx --fy --cx --cy  override the dataset's intrinsics (pixels)\n"
         "  --register-depth auto|none|TX,TY,TZ  depth not registered to colour (7-Scenes): a point's colour-camera\n"
         "                       coordinates are its depth-camera ones + (TX, TY, TZ) metres; --fx --fy --cx --cy\n"
         "                       are then the colour camera's intrinsics, the dataset's the depth camera's; depth\n"
         "                       is warped into the colour camera (of the depth image's size) and the poses moved\n"
         "                       to it. auto (default): btrf_train --mode rgbd estimates it from the training\n"
         "                       images (btrf_register_depth) and keeps it when it aligns the depth edges with the\n"
         "                       colour edges clearly better, and stores it in the model; the tools that run a\n"
         "                       model register as the model says. none: depth used as registered\n";
}

}  // namespace cli
}  // namespace btrf
