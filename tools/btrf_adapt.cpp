// btrf_adapt: keeps the split nodes of a trained model (any scene), empties its leaves and refills them from the
// frames of a dataset that have a pose (online leaf adaptation, Cavallari et al. 2017), then writes the model.
#include <chrono>
#include <cstdio>
#include <filesystem>

#include <omp.h>
#include <unistd.h>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/forest/leaf_adaptation.h"
#include "btrf/forest/model_file.h"
#include "common/cli.h"
#include "common/dataset_flags.h"

namespace {

const char* kUsage =
    "usage: btrf_adapt --model STRUCTURE --dataset DIR [--split FILE] --out MODEL [options]\n"
    "%s"
    "  --model STRUCTURE    RGB-D model file (btrf_train) whose split nodes are kept; its leaves are refilled\n"
    "  --out MODEL          model file to write (refuses to replace an existing file without --force)\n"
    "  --reservoir N        samples kept per leaf (default %d)\n"
    "  --pixels N           pixels sampled per frame (default %d)\n"
    "  --max-frames K       use only the first K frames with pose, in dataset order (default 0: all)\n"
    "  --leaves-per-frame N dirty leaves recomputed after each frame (default 0: all); the rest at the end\n"
    "  --seed S             seed of the pixel sampling and the reservoirs (default 1)\n"
    "  --threads N          threads (default: all cores)\n"
    "  --force              replace an existing model file\n"
    "  --quiet              no progress output\n";

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

int run(int argc, char** argv) {
  using namespace btrf;
  std::set<std::string> known = cli::datasetFlagNames();
  for (const char* f : {"model", "out", "reservoir", "pixels", "max-frames", "leaves-per-frame", "seed", "threads",
                        "force", "quiet", "help"})
    known.insert(f);
  const cli::Flags flags(argc, argv, known, {"force", "quiet", "help"});
  LeafAdaptationOptions o;
  if (flags.has("help")) {
    std::printf(kUsage, cli::datasetFlagsHelp(), o.reservoir_size, o.pixels_per_frame);
    return 0;
  }
  const std::string out = flags.required("out");
  if (std::filesystem::exists(out) && !flags.has("force")) throw Error(out + " exists; pass --force to replace it");
  o.reservoir_size = flags.integer("reservoir", o.reservoir_size);
  o.pixels_per_frame = flags.integer("pixels", o.pixels_per_frame);
  o.seed = static_cast<uint64_t>(flags.integer("seed", static_cast<int>(o.seed)));
  o.threads = flags.integer("threads", 0);
  o.validate();
  if (o.threads > 0) omp_set_num_threads(o.threads);
  const int max_frames = flags.integer("max-frames", 0);
  const int leaves_per_frame = flags.integer("leaves-per-frame", 0);
  if (max_frames < 0 || leaves_per_frame < 0) throw Error("--max-frames and --leaves-per-frame must be >= 0");
  const bool quiet = flags.has("quiet");

  const Forest structure = loadForest(flags.required("model"));
  const std::string dir = flags.required("dataset");
  const Dataset dataset = cli::openDatasetForModel(dir, flags, structure.depthRegistration(), "btrf_adapt");
  LeafAdapter adapter(structure, o);
  double add_ms = 0.0, update_ms = 0.0;
  int64_t frames = 0, pixels = 0;
  const bool tty = ::isatty(2);
  for (size_t i = 0; i < dataset.frames.size() && (max_frames == 0 || frames < max_frames); ++i) {
    if (!dataset.frames[i].has_pose) continue;
    const RgbdFrame frame = dataset.load(i);
    auto t0 = std::chrono::steady_clock::now();
    pixels += adapter.addFrame(frame, frame.world_from_camera);
    add_ms += msSince(t0);
    t0 = std::chrono::steady_clock::now();
    adapter.updateLeaves(leaves_per_frame);
    update_ms += msSince(t0);
    ++frames;
    if (!quiet && (tty || frames % 50 == 0))
      std::fprintf(stderr, "%s  %lld frames, %lld leaves filled%s", tty ? "\r" : "", static_cast<long long>(frames),
                   static_cast<long long>(adapter.stats().leaves_filled), tty ? "   " : "\n");
  }
  if (!quiet && tty) std::fprintf(stderr, "\n");
  if (frames == 0) throw Error("no frame with pose in " + dir);
  auto t0 = std::chrono::steady_clock::now();
  adapter.updateLeaves(0);
  const double final_ms = msSince(t0);
  Forest adapted = adapter.forest();
  adapted.setDepthRegistration(dataset.registration);  // how the frames that filled its leaves were read
  saveForest(adapted, out);
  const LeafAdaptationStats s = adapter.stats();
  std::printf(
      "btrf_adapt: %s: %lld frames, %lld pixels, addFrame %.2f ms/frame, updateLeaves %.2f ms/frame (+ %.1f ms "
      "at the end), %lld of %lld leaves filled (%.1f %%), %lld samples held of %lld seen, reservoirs %.1f MB "
      "(bound %d x %lld leaves x %lld B = %.1f MB)\n",
      out.c_str(), static_cast<long long>(frames), static_cast<long long>(pixels), add_ms / frames,
      update_ms / frames, final_ms, static_cast<long long>(s.leaves_filled), static_cast<long long>(s.leaves_total),
      100.0 * s.leaves_filled / std::max<int64_t>(s.leaves_total, 1), static_cast<long long>(s.samples),
      static_cast<long long>(s.samples_seen), s.bytes / 1e6, o.reservoir_size,
      static_cast<long long>(s.leaves_total), static_cast<long long>(LeafAdapter::kBytesPerSample),
      o.reservoir_size * s.leaves_total * LeafAdapter::kBytesPerSample / 1e6);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_adapt", run, argc, argv);
}
