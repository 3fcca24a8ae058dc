// btrf_make_synthetic: writes the synthetic scene (btrf::SyntheticScene) as a flat dataset folder.
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "btrf/dataset/colmap.h"
#include "btrf/synthetic/synthetic.h"
#include "btrf/synthetic/synthetic_sfm.h"
#include "common/cli.h"

namespace {

const char kUsage[] =
    "usage: btrf_make_synthetic --out DIR [options]\n"
    "Writes the synthetic RGB-D room as a flat dataset folder: frame-%06d.{color,depth}.png,\n"
    "frame-%06d.pose.txt, camera-intrinsics.txt, train.txt, test.txt.\n"
    "  --out DIR            output folder (created; must be empty unless --force)\n"
    "  --seed S             scene seed (default 1)\n"
    "  --frames N           trajectory length (default 200)\n"
    "  --width W            image width (default 640)\n"
    "  --height H           image height (default 480)\n"
    "  --focal F            focal length in pixels (default 585 * W / 640)\n"
    "  --block B            train/test split in alternating blocks of B frames (default 20)\n"
    "  --depth-noise M      depth noise std. dev. at 1 m, metres (default 0.004)\n"
    "  --hole-fraction F    fraction of pixels with depth holes (default 0.03)\n"
    "  --image-noise G      colour noise std. dev., grey levels (default 3)\n"
    "  --colmap             also write DIR/colmap/{cameras,images,points3D}.txt: the training frames as a COLMAP\n"
    "                       text model (3D points at their SIFT keypoints, observations by projection), for\n"
    "                       btrf_train --mode rgb --colmap DIR/colmap --images DIR\n"
    "  --force              write into a non-empty DIR (existing frames are replaced)\n"
    "  --help               print this and exit\n";

struct Settings {
  std::string out;
  bool force = false;
  bool colmap = false;
  btrf::SyntheticSceneOptions scene;
};

// Reads the flags (btrf::cli::Flags: --name value); throws std::invalid_argument / btrf::Error on bad ones.
Settings parseSettings(const btrf::cli::Flags& flags) {
  Settings s;
  btrf::SyntheticSceneOptions& o = s.scene;
  s.out = flags.required("out");
  s.force = flags.has("force");
  s.colmap = flags.has("colmap");
  const int seed = flags.integer("seed", static_cast<int>(o.seed));
  if (seed < 0) throw std::invalid_argument("--seed must be non-negative");
  o.seed = static_cast<uint64_t>(seed);
  o.frames = flags.integer("frames", o.frames);
  o.width = flags.integer("width", o.width);
  o.height = flags.integer("height", o.height);
  o.block = flags.integer("block", o.block);
  o.focal_px = flags.number("focal", 585.0 * o.width / 640.0);
  o.depth_noise_m = flags.number("depth-noise", o.depth_noise_m);
  o.hole_fraction = flags.number("hole-fraction", o.hole_fraction);
  o.image_noise = flags.number("image-noise", o.image_noise);
  o.validate();
  return s;
}

// Refuses an output path that is a file, or a non-empty folder without --force.
void checkOutputFolder(const Settings& flags) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(flags.out, ec)) return;
  if (!fs::is_directory(flags.out, ec)) throw std::runtime_error(flags.out + " exists and is not a folder");
  if (!fs::is_empty(flags.out, ec) && !flags.force) {
    throw std::runtime_error(flags.out + " is not empty (use --force to write into it)");
  }
}

// Writes the folder with progress on stderr and a summary line on stdout.
void writeScene(const Settings& flags) {
  checkOutputFolder(flags);
  const auto start = std::chrono::steady_clock::now();
  const btrf::SyntheticScene scene(flags.scene);
  const int total = scene.frameCount();
  scene.writeFlatFolder(flags.out, [total](int done) {
    if (done % 20 == 0 || done == total) {
      std::fprintf(stderr, "btrf_make_synthetic: %d/%d frames\n", done, total);
    }
  });
  int train = 0;
  for (int i = 0; i < total; ++i) train += scene.isTraining(i) ? 1 : 0;
  if (flags.colmap) {
    const btrf::SfmModel model = btrf::syntheticSfmModel(scene);
    btrf::writeColmapText(model, flags.out + "/colmap");
    std::printf("btrf_make_synthetic: wrote %s/colmap: %zu images, %zu points\n", flags.out.c_str(),
                model.images.size(), model.points.size());
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("btrf_make_synthetic: wrote %s: %d frames (%d train, %d test), %dx%d, seed %llu, %.1f s\n",
              flags.out.c_str(), total, train, total - train, flags.scene.width, flags.scene.height,
              static_cast<unsigned long long>(flags.scene.seed), seconds);
}

int run(int argc, char** argv) {
  const btrf::cli::Flags flags(argc, argv,
                               {"out", "seed", "frames", "width", "height", "focal", "block", "depth-noise",
                                "hole-fraction", "image-noise", "force", "colmap", "help"},
                               {"force", "colmap", "help"});
  if (flags.has("help")) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  writeScene(parseSettings(flags));
  return 0;
}

}  // namespace

// Exit 0 on success or --help, 1 with a one-line message on bad flags or errors.
int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_make_synthetic", run, argc, argv);
}
