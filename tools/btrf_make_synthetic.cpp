// btrf_make_synthetic: writes the synthetic scene (btrf::SyntheticScene) as a flat dataset folder.
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "btrf/dataset/synthetic.h"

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
    "  --force              write into a non-empty DIR (existing frames are replaced)\n"
    "  --help               print this and exit\n";

struct Flags {
  std::string out;
  bool force = false;
  bool focal_given = false;
  btrf::SyntheticSceneOptions scene;
};

// Parses a whole-string integer; throws std::runtime_error naming the flag otherwise.
long long parseInteger(const std::string& flag, const std::string& text) {
  size_t used = 0;
  long long value = 0;
  try {
    value = std::stoll(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size()) {
    throw std::runtime_error(flag + " expects an integer, got '" + text + "'");
  }
  return value;
}

// Parses a whole-string floating-point number; throws std::runtime_error naming the flag otherwise.
double parseNumber(const std::string& flag, const std::string& text) {
  size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size()) {
    throw std::runtime_error(flag + " expects a number, got '" + text + "'");
  }
  return value;
}

// Parses an int flag value within [lo, hi]; throws std::runtime_error otherwise.
int parseInt(const std::string& flag, const std::string& text, long long lo, long long hi) {
  const long long v = parseInteger(flag, text);
  if (v < lo || v > hi) {
    throw std::runtime_error(flag + " must be within " + std::to_string(lo) + ".." + std::to_string(hi));
  }
  return static_cast<int>(v);
}

// Applies one flag that takes a value; returns false when the flag is unknown.
bool applyValueFlag(const std::string& flag, const std::string& value, Flags& flags) {
  btrf::SyntheticSceneOptions& s = flags.scene;
  if (flag == "--out") {
    flags.out = value;
  } else if (flag == "--seed") {
    const long long seed = parseInteger(flag, value);
    if (seed < 0) throw std::runtime_error("--seed must be non-negative");
    s.seed = static_cast<uint64_t>(seed);
  } else if (flag == "--frames") {
    s.frames = parseInt(flag, value, 1, 1000000);
  } else if (flag == "--width") {
    s.width = parseInt(flag, value, 1, 4096);
  } else if (flag == "--height") {
    s.height = parseInt(flag, value, 1, 4096);
  } else if (flag == "--block") {
    s.block = parseInt(flag, value, 1, 1000000);
  } else if (flag == "--focal") {
    s.focal_px = parseNumber(flag, value);
    flags.focal_given = true;
  } else if (flag == "--depth-noise") {
    s.depth_noise_m = parseNumber(flag, value);
  } else if (flag == "--hole-fraction") {
    s.hole_fraction = parseNumber(flag, value);
  } else if (flag == "--image-noise") {
    s.image_noise = parseNumber(flag, value);
  } else {
    return false;
  }
  return true;
}

// Parses argv into flags; returns false when --help was asked. Throws std::runtime_error on bad flags.
bool parseFlags(int argc, char** argv, Flags& flags) {
  for (int k = 1; k < argc; ++k) {
    const std::string flag = argv[k];
    if (flag == "--help" || flag == "-h") return false;
    if (flag == "--force") {
      flags.force = true;
      continue;
    }
    if (flag.rfind("--", 0) != 0) throw std::runtime_error("unexpected argument '" + flag + "'");
    if (k + 1 >= argc) throw std::runtime_error(flag + " needs a value");
    if (!applyValueFlag(flag, argv[++k], flags)) throw std::runtime_error("unknown flag " + flag);
  }
  if (flags.out.empty()) throw std::runtime_error("--out DIR is required (see --help)");
  if (!flags.focal_given) flags.scene.focal_px = 585.0 * flags.scene.width / 640.0;
  flags.scene.validate();
  return true;
}

// Refuses an output path that is a file, or a non-empty folder without --force.
void checkOutputFolder(const Flags& flags) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(flags.out, ec)) return;
  if (!fs::is_directory(flags.out, ec)) throw std::runtime_error(flags.out + " exists and is not a folder");
  if (!fs::is_empty(flags.out, ec) && !flags.force) {
    throw std::runtime_error(flags.out + " is not empty (use --force to write into it)");
  }
}

// Writes the folder with progress on stderr and a summary line on stdout.
void run(const Flags& flags) {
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
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("btrf_make_synthetic: wrote %s: %d frames (%d train, %d test), %dx%d, seed %llu, %.1f s\n",
              flags.out.c_str(), total, train, total - train, flags.scene.width, flags.scene.height,
              static_cast<unsigned long long>(flags.scene.seed), seconds);
}

}  // namespace

// Exit 0 on success or --help, 1 with a one-line message on bad flags or errors.
int main(int argc, char** argv) {
  try {
    Flags flags;
    if (!parseFlags(argc, argv, flags)) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    run(flags);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "btrf_make_synthetic: error: %s\n", e.what());
    return 1;
  }
}
