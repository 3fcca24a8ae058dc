// btrf_export_map: the scene of a model as a PCD file (PCL), for CloudCompare, pcl_viewer, RViz or a planner:
// the map btrf_train wrote beside the model, or one built from a dataset's frames with pose.
#include <cstdio>
#include <filesystem>
#include <set>
#include <string>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/map/map_cloud.h"
#include "common/cli.h"
#include "common/dataset_flags.h"

namespace {

const char* kUsage =
    "usage: btrf_export_map --model MODEL --pcd OUT.pcd [--dataset DIR [--split FILE] [--voxel M]] [--force]\n"
    "Writes the scene of MODEL as a binary PCD file (x y z rgb, the model's world frame): the map that\n"
    "btrf_train wrote beside it (MODEL without .btrf + .map.pcd), or, with --dataset, one built from the dataset's\n"
    "frames with pose (their depth, every --stride-th pixel, voxel-filtered).\n"
    "%s"
    "  --model MODEL        the model (its map file is read unless --dataset is given)\n"
    "  --pcd OUT            PCD file to write (refuses to replace one without --force)\n"
    "  --voxel M            with --dataset: voxel edge in metres (default 0.02)\n"
    "  --stride N           with --dataset: every N-th pixel in u and v (default 4)\n"
    "  --force              replace OUT\n"
    "  --quiet              no progress output\n";

int run(int argc, char** argv) {
  using namespace btrf;
  std::set<std::string> known = cli::datasetFlagNames();
  for (const char* f : {"model", "pcd", "voxel", "stride", "force", "quiet", "help"}) known.insert(f);
  const cli::Flags flags(argc, argv, known, {"force", "quiet", "help"});
  if (flags.has("help")) {
    std::printf(kUsage, cli::datasetFlagsHelp());
    return 0;
  }
  const std::string model = flags.required("model");
  const std::string out = flags.required("pcd");
  if (std::filesystem::exists(out) && !flags.has("force")) throw Error(out + " exists; pass --force to replace it");
  if (!std::filesystem::exists(model)) throw Error("no model " + model);
  MapCloud cloud;
  std::string source;
  if (flags.has("dataset")) {
    MapCloudOptions o;
    o.voxel_m = flags.number("voxel", o.voxel_m);
    o.pixel_stride = flags.integer("stride", o.pixel_stride);
    MapCloudBuilder builder(o);
    const Dataset dataset = openDataset(flags.str("dataset"), cli::datasetOptions(flags));
    size_t posed = 0;
    for (const FrameRecord& f : dataset.frames) posed += f.has_pose;
    if (posed == 0) throw Error(flags.str("dataset") + ": no frame with a pose");
    for (size_t i = 0, done = 0; i < dataset.frames.size(); ++i) {
      if (!dataset.frames[i].has_pose) continue;
      const RgbdFrame frame = dataset.load(i);
      builder.add(frame, frame.world_from_camera);
      if (!flags.has("quiet") && (++done % 50 == 0 || done == posed))
        std::fprintf(stderr, "btrf_export_map: %zu / %zu frames\n", done, posed);
    }
    cloud = builder.cloud();
    source = std::to_string(posed) + " frames of " + flags.str("dataset");
  } else {
    for (const char* f : {"voxel", "stride", "split"})
      if (flags.has(f)) throw Error(std::string("--") + f + " applies with --dataset only");
    const std::string map = mapPathFor(model);
    if (!std::filesystem::exists(map))
      throw Error("no map beside " + model + " (" + map + "); train with btrf_train (it writes one unless "
                  "--map-voxel 0) or build one here with --dataset DIR");
    cloud = loadMapCloud(map);
    source = map;
  }
  saveMapCloud(out, cloud);
  std::printf("btrf_export_map: %s: %zu points from %s\n", out.c_str(), cloud.size(), source.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_export_map", run, argc, argv);
}
