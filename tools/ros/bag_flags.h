#pragma once
// The flags of the tools that read training frames from a bag (btrf_train --bag, btrf_bag_to_dataset), and the
// reading with progress on stderr.
#include <cstdio>
#include <set>
#include <string>

#include <unistd.h>

#include "bag_reader.h"
#include "common/cli.h"

namespace btrf {
namespace bag {

inline const std::set<std::string>& bagFlagNames() {
  static const std::set<std::string> names = {"bag",          "rgb-topic",         "depth-topic",    "info-topic",
                                              "map-frame",    "camera-frame",      "keyframe-distance",
                                              "keyframe-angle", "max-tf-gap",      "max-keyframes",  "depth-offset"};
  return names;
}

inline BagReaderOptions bagReaderOptions(const cli::Flags& flags) {
  BagReaderOptions o;
  o.rgb_topic = flags.str("rgb-topic", o.rgb_topic);
  o.depth_topic = flags.str("depth-topic", o.depth_topic);
  o.info_topic = flags.str("info-topic", o.info_topic);
  o.map_frame = flags.str("map-frame", o.map_frame);
  o.camera_frame = flags.str("camera-frame", o.camera_frame);
  o.keyframes.distance_m = flags.number("keyframe-distance", o.keyframes.distance_m);
  o.keyframes.angle_deg = flags.number("keyframe-angle", o.keyframes.angle_deg);
  o.max_tf_gap_s = flags.number("max-tf-gap", o.max_tf_gap_s);
  o.max_depth_offset_s = flags.number("depth-offset", o.max_depth_offset_s);
  o.max_keyframes = flags.integer("max-keyframes", static_cast<int>(o.max_keyframes));
  o.validate();
  return o;
}

inline const char* bagFlagsHelp() {
  return "  --bag BAG            a recording: colour, depth, camera_info and the camera pose on /tf (a SLAM's\n"
         "                       map -> ... -> camera chain), interpolated at each image stamp\n"
         "  --rgb-topic T        colour images, sensor_msgs/Image or CompressedImage\n"
         "                       (default /camera/rgb/image_rect_color)\n"
         "  --depth-topic T      depth registered to colour, 16UC1 mm or 32FC1 m, or compressedDepth\n"
         "                       (default /camera/depth_registered/image_raw)\n"
         "  --info-topic T       camera_info of the colour camera (default /camera/rgb/camera_info)\n"
         "  --map-frame F        the model's world frame on tf (default map)\n"
         "  --camera-frame F     the camera's frame on tf (default: each image's frame_id)\n"
         "  --keyframe-distance M  keep an image only when the camera moved M metres since the last kept one ...\n"
         "  --keyframe-angle DEG   ... or turned DEG degrees (defaults 0 and 0: every image with a pose; set them,\n"
         "                       e.g. 0.01 and 1, or --max-keyframes to bound memory on a long recording)\n"
         "  --max-tf-gap S       skip images whose pose would be interpolated between tf samples more than S seconds\n"
         "                       apart: SLAM lost tracking there (default 0.25)\n"
         "  --depth-offset S     colour and depth stamps at most S seconds apart (default 0.02)\n"
         "  --max-keyframes N    stop after N keyframes (default 0: no cap; each 640x480 keyframe holds 2.2 MB)\n";
}

// Reads the bag with a progress line on stderr (rewritten in place on a terminal, every 10 % in a log) and the
// summary at the end.
inline BagFrames readBagWithProgress(const std::string& tool, const std::string& path, const BagReaderOptions& o,
                                     bool quiet, BagReadSummary* summary) {
  const bool tty = ::isatty(2);
  int last_decile = -1;
  BagFrames frames = readBagFrames(path, o, summary, [&](double fraction, const BagReadSummary& s) {
    if (quiet) return;
    const int decile = static_cast<int>(fraction * 10.0);
    if (!tty && decile == last_decile) return;
    last_decile = decile;
    std::fprintf(stderr, "%s%s: reading %s: %3.0f %%, %lld images, %lld keyframes%s", tty ? "\r" : "", tool.c_str(),
                 path.c_str(), fraction * 100.0, static_cast<long long>(s.images), static_cast<long long>(s.keyframes),
                 tty ? "   " : "\n");
  });
  if (!quiet) {
    if (tty) std::fprintf(stderr, "\n");
    std::fprintf(stderr, "%s: %s (map frame %s, camera frame %s):\n%s\n", tool.c_str(), path.c_str(),
                 o.map_frame.c_str(), frames.camera_frame.c_str(), summary->text().c_str());
  }
  return frames;
}

}  // namespace bag
}  // namespace btrf
