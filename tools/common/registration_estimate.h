#pragma once
// The depth-to-colour registration of a dataset estimated from its images (geometry/depth_registration.h):
// btrf_register_depth prints it, btrf_train and btrf_dataset_to_bag --register-depth auto (the default) adopt it.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/geometry/depth_registration.h"
#include "common/cli.h"

namespace btrf {
namespace cli {

// An estimate is adopted when its edge alignment beats reading the depth at the same pixel by this much (on
// 7-Scenes redkitchen 0.63 against 0.49; on a registered scene the two are equal).
constexpr double kMinRegistrationGain = 0.05;

// estimateDepthRegistration on `frames` frames with depth, evenly spread over the dataset's (its split's) frames.
inline DepthRegistrationEstimate estimateDatasetRegistration(const Dataset& dataset, int frames,
                                                             const DepthRegistrationSearch& search = {}) {
  std::vector<size_t> with_depth;
  for (size_t i = 0; i < dataset.frames.size(); ++i)
    if (!dataset.frames[i].depth_path.empty()) with_depth.push_back(i);
  if (with_depth.empty()) throw Error(dataset.root + ": no frame with a depth image");
  const size_t n = std::min(with_depth.size(), static_cast<size_t>(std::max(frames, 1)));
  std::vector<cv::Mat> colour, depth;
  for (size_t k = 0; k < n; ++k) {
    const RgbdFrame f = dataset.load(with_depth[k * with_depth.size() / n]);
    colour.push_back(f.color);
    depth.push_back(f.depth);
  }
  return estimateDepthRegistration(colour, depth, dataset.camera, search);
}

// --register-depth auto (the default) for the RGB-D forest on --dataset (btrf_train) and a bag written as a driver writes it (btrf_dataset_to_bag): the registration estimated from
// kRegistrationFrames training frames (btrf_register_depth's estimate), adopted when it aligns the depth edges
// with the colour edges clearly better than reading the depth at the same pixel (kMinRegistrationGain).
// With --fx (and the others) the colour camera is the one given and only the translation is estimated.
constexpr int kRegistrationFrames = 50;

// *report: one line for stdout, printed once the model is written (an error stays one line).
// tool: the report's prefix; noun: what the frames are ("training frames").
inline DatasetOptions withAutoRegistration(const char* tool, const char* noun, const std::string& dir,
                                           const Flags& flags, DatasetOptions o, std::string* report) {
  const auto t0 = std::chrono::steady_clock::now();
  DatasetOptions plain = o;
  plain.intrinsics = IntrinsicsOverride{};  // the dataset's own intrinsics
  Dataset dataset = openDataset(dir, plain);
  bool has_depth = false;
  for (const FrameRecord& f : dataset.frames) has_depth = has_depth || !f.depth_path.empty();
  if (!has_depth) return o;
  // The depth camera openDataset registers from (a flat folder's depth-intrinsics.txt even beside
  // camera-intrinsics.txt): the raw frames are read as seen by it.
  DatasetOptions probe = plain;
  probe.register_depth = Eigen::Vector3d::Zero();
  const CameraModel depth_camera = openDataset(dir, probe).registration->depth_camera;
  // A flat folder that states both cameras: its colour camera is known, only the translation is estimated.
  std::optional<CameraModel> stated_colour;
  if (!(depth_camera == dataset.camera)) {
    stated_colour = dataset.camera;
    plain.intrinsics = IntrinsicsOverride{depth_camera.fx, depth_camera.fy, depth_camera.cx, depth_camera.cy};
    dataset = openDataset(dir, plain);
  }
  DepthRegistrationSearch search;
  const bool given_fx = flags.has("fx") || stated_colour;
  const double known_fx = flags.has("fx") ? flags.number("fx", 0) : stated_colour ? stated_colour->fx : 0.0;
  if (given_fx) {
    search.min_fx = known_fx - 0.5;
    search.max_fx = known_fx + 0.5;
  }
  if (!flags.has("quiet"))
    std::fprintf(stderr, "%s: estimating the depth registration from up to %d %s\n", tool, kRegistrationFrames, noun);
  DepthRegistrationEstimate e;
  char line[512];
  try {
    e = estimateDatasetRegistration(dataset, kRegistrationFrames, search);
  } catch (const Error& err) {
    *report = std::string(tool) + ": depth used as registered (no registration estimated: " + err.what() + ")";
    return o;
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (e.score < e.score_same_pixel + kMinRegistrationGain) {
    std::snprintf(
        line, sizeof(line),
        "%s: depth used as registered (edge alignment %.3f at the same pixel, %.3f at the best registration "
        "of %d frames: no clear gain; %.1f s)",
        tool, e.score_same_pixel, e.score, e.frames, s);
    *report = line;
    return o;
  }
  o.register_depth = e.colour_from_depth;
  // The colour camera: the values given, else those the folder states, else the estimate for the focal lengths
  // (fy = fx, as searched) and the depth camera's principal point.
  const auto colour = [&](const char* flag, double stated, double estimated) {
    return flags.has(flag) ? flags.number(flag, 0) : stated_colour ? stated : estimated;
  };
  const double fx = colour("fx", stated_colour ? stated_colour->fx : 0.0, e.fx);
  o.intrinsics.fx = fx;
  o.intrinsics.fy = colour("fy", stated_colour ? stated_colour->fy : 0.0, fx);
  o.intrinsics.cx = colour("cx", stated_colour ? stated_colour->cx : 0.0, depth_camera.cx);
  o.intrinsics.cy = colour("cy", stated_colour ? stated_colour->cy : 0.0, depth_camera.cy);
  std::snprintf(
      line, sizeof(line),
      "%s: depth registered to colour, estimated from %d %s in %.1f s: colour fx %.1f, "
      "colour-from-depth %.3f,%.3f,%.3f m (edge alignment %.3f against %.3f at the same pixel)",
      tool, e.frames, noun, s, fx, e.colour_from_depth.x(), e.colour_from_depth.y(), e.colour_from_depth.z(), e.score,
      e.score_same_pixel);
  *report = line;
  return o;
}

}  // namespace cli
}  // namespace btrf
