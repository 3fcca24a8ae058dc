// btrf_bag_to_dataset: writes the keyframes of a driver + SLAM recording (colour, depth, camera_info, the camera
// pose on /tf) as a flat dataset folder, so that btrf_train --dataset, btrf_evaluate and the COLMAP path read a
// user's own recording as they read 7-Scenes.
#include <cstdio>
#include <string>

#include "bag_flags.h"
#include "btrf/error.h"
#include "common/cli.h"

namespace {

const char* kUsage =
    "usage: btrf_bag_to_dataset --bag BAG --out DIR [options]\n"
    "Writes DIR/frame-%%06d.{color.png,depth.png,pose.txt} (frame number = the image's position in the bag),\n"
    "DIR/camera-intrinsics.txt and DIR/timestamps.txt: the flat layout btrf_train and btrf_evaluate read.\n"
    "%s"
    "  --out DIR            folder to write (refuses to replace an existing one without --force)\n"
    "  --force              replace DIR (the old one is removed only once the new one is complete)\n"
    "  --quiet              no progress output\n";

int run(int argc, char** argv) {
  using namespace btrf;
  std::set<std::string> known = bag::bagFlagNames();
  for (const char* f : {"out", "force", "quiet", "help"}) known.insert(f);
  const cli::Flags flags(argc, argv, known, {"force", "quiet", "help"});
  if (flags.has("help")) {
    std::printf(kUsage, bag::bagFlagsHelp());
    return 0;
  }
  const std::string path = flags.required("bag");
  const std::string out = flags.required("out");
  const bag::BagReaderOptions o = bag::bagReaderOptions(flags);
  bag::BagReadSummary summary;
  const bag::BagFrames frames =
      bag::readBagWithProgress("btrf_bag_to_dataset", path, o, flags.has("quiet"), &summary);
  bag::writeBagDataset(frames, out, flags.has("force"));
  std::printf("btrf_bag_to_dataset: %s: %zu frames of %lld images, camera %dx%d fx %.2f fy %.2f cx %.2f cy %.2f\n",
              out.c_str(), frames.frames.size(), static_cast<long long>(summary.images), frames.camera.width,
              frames.camera.height, frames.camera.fx, frames.camera.fy, frames.camera.cx, frames.camera.cy);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_bag_to_dataset", run, argc, argv);
}
