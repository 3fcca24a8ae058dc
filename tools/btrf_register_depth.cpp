// btrf_register_depth: estimates how a dataset's unregistered depth maps into its colour images (the colour
// focal length and the colour-from-depth translation) from the images alone, by aligning the depth images'
// occluding edges with the colour gradients, and prints the dataset flags that register it.
#include <cstdio>
#include <set>
#include <string>
#include <vector>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/geometry/depth_registration.h"
#include "common/cli.h"
#include "common/dataset_flags.h"
#include "common/registration_estimate.h"

namespace {

const char* kUsage =
    "usage: btrf_register_depth --dataset DIR [--split FILE] [--frames N] [options]\n"
    "Estimates the registration of DIR's depth to its colour images from N frames of FILE (evenly spread; use\n"
    "training frames): the colour focal length (fy = fx, the principal point the depth camera's) and the\n"
    "colour-from-depth translation (x, y; z = 0), by the best alignment of depth edges with colour gradients. No\n"
    "pose is read. Prints the flags that register the depth for btrf_train, btrf_evaluate and the other tools.\n"
    "  --dataset DIR        dataset folder (any format with depth; detected)\n"
    "  --format NAME        auto | 7scenes | flat | 12scenes | tum (default auto)\n"
    "  --split FILE         frames or sequences to use (default: every frame of DIR)\n"
    "  --frames N           frames used (default 50)\n"
    "  --min-fx --max-fx    colour focal lengths searched (default 0.8 and 1.05 x the depth camera's fx)\n"
    "  --max-translation M  |x| and |y| searched, metres (default 0.06)\n";

int run(int argc, char** argv) {
  using namespace btrf;
  std::set<std::string> known = cli::datasetFlagNames();
  for (const char* f : {"frames", "min-fx", "max-fx", "max-translation", "help"}) known.insert(f);
  const cli::Flags flags(argc, argv, known, {"help"});
  if (flags.has("help")) {
    std::printf("%s", kUsage);
    return 0;
  }
  const std::string dir = flags.required("dataset");
  for (const char* f : {"register-depth", "fx", "fy", "cx", "cy"})
    if (flags.has(f))
      throw Error(std::string("--") + f + ": the depth camera is the dataset's own; nothing to override");
  const int want = flags.integer("frames", 50);
  if (want < 1) throw Error("--frames must be >= 1");
  DepthRegistrationSearch search;
  search.min_fx = flags.number("min-fx", search.min_fx);
  search.max_fx = flags.number("max-fx", search.max_fx);
  search.max_translation_m = flags.number("max-translation", search.max_translation_m);
  for (const char* f : {"min-fx", "max-fx", "max-translation"})
    if (flags.has(f) && !(flags.number(f, 0) > 0.0)) throw Error(std::string("--") + f + " must be positive");
  const Dataset dataset = openDataset(dir, cli::datasetOptions(flags));
  const DepthRegistrationEstimate e = cli::estimateDatasetRegistration(dataset, want, search);
  const CameraModel& c = dataset.camera;
  std::printf("btrf_register_depth: %d frames, %ld depth-edge pixels; depth camera fx %.1f fy %.1f cx %.1f cy %.1f\n",
              e.frames, e.edge_pixels, c.fx, c.fy, c.cx, c.cy);
  std::printf("  colour focal length     %.1f px\n", e.fx);
  std::printf("  colour-from-depth       %.3f %.3f %.3f m\n", e.colour_from_depth.x(), e.colour_from_depth.y(),
              e.colour_from_depth.z());
  std::printf("  edge alignment          %.4f (read at the same pixel: %.4f)\n", e.score, e.score_same_pixel);
  std::printf("  btrf_train --register-depth auto (the default) %s it (a gain of %.2f or more)\n",
              e.score >= e.score_same_pixel + cli::kMinRegistrationGain ? "adopts" : "does not adopt",
              cli::kMinRegistrationGain);
  const double lo = search.min_fx > 0 ? search.min_fx : 0.8 * dataset.camera.fx;
  const double hi = search.max_fx > 0 ? search.max_fx : 1.05 * dataset.camera.fx;
  if (e.fx <= lo + 0.5 || e.fx >= hi - 0.5)
    std::printf("  warning: the focal length is at the edge of the search (--min-fx --max-fx)\n");
  std::printf("flags: --fx %.1f --fy %.1f --cx %.1f --cy %.1f --register-depth %.3f,%.3f,0\n", e.fx, e.fx, c.cx, c.cy,
              e.colour_from_depth.x(), e.colour_from_depth.y());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_register_depth", run, argc, argv);
}
