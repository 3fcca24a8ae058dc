// btrf_dataset_to_bag: writes a dataset sequence (any layout btrf::openDataset reads) into a rosbag, as an
// RGB-D driver would publish it, with the ground-truth camera pose as tf map_gt -> camera_gt:
//   /camera/rgb/image_rect_color       sensor_msgs/Image bgr8
//   /camera/depth_registered/image_raw sensor_msgs/Image 16UC1 millimetres, 0 invalid, registered to colour
//   /camera/rgb/camera_info            sensor_msgs/CameraInfo (K of the colour camera, no distortion)
//   /tf                                tf2_msgs/TFMessage map_gt -> camera_gt (the colour camera's pose; frames
//                                      with a pose only)
// Depth that is not registered to colour (7-Scenes) is registered as a driver's depth_registered topic is: by the
// registration btrf_train estimates (--register-depth auto, the default: from the folder's train.txt frames when it
// has one, else from the frames written), a model's (--model), or one given
// (--register-depth TX,TY,TZ with the colour --fx --fy); the camera_info and the poses are then the colour camera's.
// Frame i is stamped start + i / rate; every message is recorded at its stamp.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include <rosbag/bag.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_msgs/TFMessage.h>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/geometry/pose.h"
#include "btrf/ros/conversions.h"
#include "btrf/forest/model_file.h"
#include "common/cli.h"
#include "common/dataset_flags.h"
#include "common/registration_estimate.h"

namespace {

using namespace btrf;

const char* kUsage =
    "usage: btrf_dataset_to_bag --dataset DIR [--split FILE] --out BAG [options]\n"
    "%s"
    "  --out BAG            bag to write\n"
    "  --rate HZ            frame rate of the stamps (default 30)\n"
    "  --start SECONDS      stamp of the first frame (default 1600000000)\n"
    "  --frame-id NAME      frame_id of the images (default camera_rgb_optical_frame)\n"
    "  --model FILE         with --register-depth auto: register the depth as this model's training frames were\n"
    "                       (its stored registration and colour camera; a model without one: as registered)\n"
    "                       instead of estimating it from the frames\n"
    "  --force              overwrite BAG\n";

constexpr char kColorTopic[] = "/camera/rgb/image_rect_color";
constexpr char kDepthTopic[] = "/camera/depth_registered/image_raw";
constexpr char kInfoTopic[] = "/camera/rgb/camera_info";
constexpr char kGroundTruthParent[] = "map_gt";
constexpr char kGroundTruthChild[] = "camera_gt";

tf2_msgs::TFMessage groundTruthMessage(const Eigen::Matrix4d& world_from_camera, const ::ros::Time& stamp) {
  const Pose pose = poseFromMatrix(world_from_camera);
  geometry_msgs::TransformStamped t;
  t.header.stamp = stamp;
  t.header.frame_id = kGroundTruthParent;
  t.child_frame_id = kGroundTruthChild;
  t.transform = btrf::ros::transformToMsg(pose);
  tf2_msgs::TFMessage m;
  m.transforms.push_back(t);
  return m;
}

void writeBag(const Dataset& dataset, const std::string& path, double rate, double start, const std::string& frame_id) {
  const std::string partial = path + ".partial";
  try {
    rosbag::Bag bag(partial, rosbag::bagmode::Write);
    for (size_t i = 0; i < dataset.frames.size(); ++i) {
      const RgbdFrame frame = dataset.load(i);
      if (frame.depth.empty()) throw Error(dataset.frames[i].name + ": the frame has no depth image");
      std_msgs::Header header;
      header.seq = uint32_t(i);
      header.stamp = ::ros::Time(start) + ::ros::Duration(double(i) / rate);  // no rounding error of start + i/rate
      header.frame_id = frame_id;
      const btrf::ros::FrameMessages m = btrf::ros::frameToMessages(frame, header);
      bag.write(kColorTopic, header.stamp, m.color);
      bag.write(kDepthTopic, header.stamp, m.depth);
      bag.write(kInfoTopic, header.stamp, m.info);
      if (frame.has_pose) bag.write("/tf", header.stamp, groundTruthMessage(frame.world_from_camera, header.stamp));
    }
    bag.close();
  } catch (...) {
    std::filesystem::remove(partial);
    throw;
  }
  std::filesystem::rename(partial, path);
}

int run(int argc, char** argv) {
  std::set<std::string> known = cli::datasetFlagNames();
  for (const char* f : {"out", "rate", "start", "frame-id", "model", "force", "help", "quiet"}) known.insert(f);
  const cli::Flags flags(argc, argv, known, {"force", "help", "quiet"});
  if (flags.has("help")) {
    std::printf(kUsage, cli::datasetFlagsHelp());
    return 0;
  }
  const std::string out = flags.required("out");
  const double rate = flags.number("rate", 30.0);
  const double start = flags.number("start", 1600000000.0);
  const std::string frame_id = flags.str("frame-id", "camera_rgb_optical_frame");
  if (!(rate > 0) || !std::isfinite(rate)) throw Error("--rate must be > 0");
  if (!(start > 0) || start > 4e9) throw Error("--start must be in (0, 4e9] seconds");
  if (frame_id.empty()) throw Error("--frame-id must not be empty");
  if (std::filesystem::exists(out) && !flags.has("force"))
    throw Error(out + " exists (use --force to overwrite)");
  const std::filesystem::path out_dir = std::filesystem::absolute(out).parent_path();
  if (!std::filesystem::is_directory(out_dir)) throw Error("cannot write " + out + ": no folder " + out_dir.string());
  const std::string dir = flags.required("dataset");
  // Depth as a driver's depth_registered topic carries it: registered to colour.
  std::string registration;
  DatasetOptions options = cli::datasetOptions(flags);
  const cli::RegistrationChoice choice = cli::registrationChoice(flags);
  if (flags.has("model") && choice != cli::RegistrationChoice::kAuto)
    throw Error("--model and --register-depth " + flags.str("register-depth") + " exclude each other");
  if (flags.has("model")) {
    const std::optional<DepthRegistration> g = loadForest(flags.str("model")).depthRegistration();
    options = cli::datasetOptionsForModel(flags, g, "btrf_dataset_to_bag");
    registration = g ? "registered as the model's training frames" : "as registered (the model's training frames were)";
  } else if (choice == cli::RegistrationChoice::kAuto) {
    // From the frames btrf_train estimates it from (the folder's train.txt, when there is one), so that a bag of
    // the test frames carries the registration of the model trained on the folder (estimates from other frames
    // of the same camera differ by a few pixels of focal length: 4 points at 2 cm / 2 deg on redkitchen).
    std::string report;
    DatasetOptions probe = options;
    const std::filesystem::path train = std::filesystem::path(dir) / "train.txt";
    const bool from_train = std::filesystem::is_regular_file(train);
    if (from_train) probe.split_file = train.string();
    probe = cli::withAutoRegistration("btrf_dataset_to_bag", from_train ? "frames of train.txt" : "frames", dir, flags,
                                      probe, &report);
    options.register_depth = probe.register_depth;
    options.intrinsics = probe.intrinsics;
    if (!flags.has("quiet")) std::printf("%s\n", report.c_str());
    registration = options.register_depth ? "registered to colour (estimated)" : "as registered";
  } else {
    registration = choice == cli::RegistrationChoice::kNone ? "as registered (--register-depth none)"
                                                            : "registered to colour (--register-depth)";
  }
  const Dataset dataset = openDataset(dir, options);
  if (dataset.frames.empty()) throw Error(dir + ": no frames");
  writeBag(dataset, out, rate, start, frame_id);
  const Eigen::Vector3d t = dataset.registration ? dataset.registration->colour_from_depth : Eigen::Vector3d::Zero();
  std::printf("btrf_dataset_to_bag: %zu frames of %s (%s) at %g Hz -> %s; depth %s", dataset.frames.size(),
              dir.c_str(), toString(dataset.format).c_str(), rate, out.c_str(), registration.c_str());
  if (dataset.registration)
    std::printf(" (colour-from-depth %.3f,%.3f,%.3f m)", t.x(), t.y(), t.z());
  std::printf(", camera_info fx %.1f fy %.1f cx %.1f cy %.1f\n", dataset.camera.fx, dataset.camera.fy,
              dataset.camera.cx, dataset.camera.cy);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_dataset_to_bag", run, argc, argv);
}
