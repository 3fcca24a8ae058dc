// slam_bag_writer: a recording as a camera driver and a SLAM stack would leave it, made from a dataset folder
// with ground truth, to test btrf_train --bag and btrf_bag_to_dataset on a bag that the package's own
// btrf_dataset_to_bag did not write. Unlike that writer:
//  - colour is rgb8 (openni2's encoding) and depth 16UC1 millimetres stamped 4 ms after the colour (drivers
//    that do not synchronize them), camera_info beside each colour image;
//  - the pose is not on the image stamps: the SLAM publishes map -> odom at 10 Hz (a fixed correction) and
//    odometry publishes odom -> base_link at 50 Hz, offset 7 ms from the image clock, from the ground truth
//    interpolated at its own stamps; base_link -> camera_link -> camera_rgb_optical_frame are on /tf_static;
//  - tracking is lost (no odom -> base_link samples) over every stretch of the frames listed in --lost, and
//    before the first 0.1 s;
//  - every message is recorded at its stamp plus a transport latency (images 30 ms, tf 2 ms), as rosbag record;
//  - with --gt-tf, the ground truth as a motion-capture system beside it would give it: map_gt -> camera_gt at
//    each image stamp, for every frame (lost or not; what evaluate_bag.launch reads by default).
// usage: slam_bag_writer --dataset DIR --out BAG [--lost FILE] [--rate HZ] [--gt-tf] [--fx F --fy F --cx C --cy C]
//        [--split FILE]   (only the frames of FILE, in the dataset's order)
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <set>
#include <string>

#include <Eigen/Geometry>
#include <rosbag/bag.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_msgs/TFMessage.h>

#include "btrf/dataset/dataset.h"
#include "btrf/dataset/flat_writer.h"
#include "btrf/geometry/pose.h"
#include "btrf/ros/conversions.h"

namespace {

using Eigen::Isometry3d;

std::string argument(int argc, char** argv, const std::string& name, const std::string& fallback) {
  for (int i = 1; i + 1 < argc; ++i)
    if (argv[i] == "--" + name) return argv[i + 1];
  return fallback;
}

Isometry3d isometry(const Eigen::Matrix4d& m) {
  Isometry3d t = Isometry3d::Identity();
  t.linear() = m.topLeftCorner<3, 3>();
  t.translation() = m.topRightCorner<3, 1>();
  return t;
}

// Ground truth at time s (frame units: frame i at s = i), interpolated between the neighbouring frames.
Isometry3d poseAt(const std::vector<Isometry3d>& poses, double s) {
  const int i = std::max(0, std::min(static_cast<int>(poses.size()) - 2, static_cast<int>(std::floor(s))));
  const double a = std::min(1.0, std::max(0.0, s - i));
  const Eigen::Quaterniond q0(poses[i].linear()), q1(poses[i + 1].linear());
  Isometry3d out = Isometry3d::Identity();
  out.linear() = q0.slerp(a, q1).normalized().toRotationMatrix();
  out.translation() = (1.0 - a) * poses[i].translation() + a * poses[i + 1].translation();
  return out;
}

geometry_msgs::TransformStamped stamped(const Isometry3d& t, const std::string& parent, const std::string& child,
                                        const ros::Time& stamp) {
  geometry_msgs::TransformStamped msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = parent;
  msg.child_frame_id = child;
  msg.transform = btrf::ros::transformToMsg(btrf::poseFromMatrix(t.matrix()));
  return msg;
}

int run(int argc, char** argv) {
  const std::string dir = argument(argc, argv, "dataset", "");
  const std::string out = argument(argc, argv, "out", "");
  const std::string lost_file = argument(argc, argv, "lost", "");
  const double rate = std::stod(argument(argc, argv, "rate", "30"));
  bool gt_tf = false;
  for (int i = 1; i < argc; ++i) gt_tf = gt_tf || std::string(argv[i]) == "--gt-tf";
  if (dir.empty() || out.empty()) {
    std::cerr << "usage: slam_bag_writer --dataset DIR --out BAG [--lost FILE] [--rate HZ] [--gt-tf] "
                 "[--fx F --fy F --cx C --cy C] [--split FILE]\n";
    return 2;
  }
  btrf::DatasetOptions options;  // --fx ...: the camera_info's intrinsics (the TUM scene's are in its README)
  options.split_file = argument(argc, argv, "split", "");  // only these frames (a cross-validation recording)
  for (const auto& [flag, field] : {std::pair{"fx", &options.intrinsics.fx}, std::pair{"fy", &options.intrinsics.fy},
                                    std::pair{"cx", &options.intrinsics.cx}, std::pair{"cy", &options.intrinsics.cy}}) {
    const std::string v = argument(argc, argv, flag, "");
    if (!v.empty()) *field = std::stod(v);
  }
  const btrf::Dataset dataset = btrf::openDataset(dir, options);
  std::set<std::string> lost_names;
  if (!lost_file.empty()) {
    std::ifstream in(lost_file);
    if (!in) throw std::runtime_error("cannot read " + lost_file);
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) lost_names.insert(line);
  }
  // The frames with ground truth, in order (a TUM recording has frames past the end of its motion capture: left
  // out, the next frame follows at the next frame time).
  std::vector<int> posed;
  for (int i = 0; i < static_cast<int>(dataset.frames.size()); ++i)
    if (dataset.frames[i].has_pose) posed.push_back(i);
  if (posed.empty()) throw std::runtime_error("no frame with a pose in " + dir);
  const int n = static_cast<int>(posed.size());
  std::vector<Isometry3d> truth(n);
  std::vector<bool> lost(n);
  for (int i = 0; i < n; ++i) {
    truth[i] = isometry(dataset.frames[posed[i]].world_from_camera);
    lost[i] = lost_names.count(dataset.frames[posed[i]].name) > 0;
  }
  const double t0 = 1700000000.0;
  const auto frameTime = [&](double s) { return t0 + s / rate; };
  // Tracking is lost from half a frame before the first lost frame of a stretch to half a frame after its last.
  const auto tracking = [&](double s) {
    if (s < 0.1 * rate) return false;
    const int nearest = std::max(0, std::min(n - 1, static_cast<int>(std::lround(s))));
    return !lost[nearest] && s <= n - 1;
  };

  // Static: base_link -> camera_link (a camera on a mast), camera_link -> the optical frame (REP-103 to optical).
  Isometry3d base_from_link = Isometry3d::Identity();
  base_from_link.translation() << 0.12, -0.02, 0.45;
  base_from_link.linear() = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Isometry3d link_from_optical = Isometry3d::Identity();
  link_from_optical.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // optical z forward = link x, optical x = -link y
  const Isometry3d base_from_camera = base_from_link * link_from_optical;
  // The SLAM's map -> odom correction.
  Isometry3d map_from_odom = Isometry3d::Identity();
  map_from_odom.translation() << 0.3, -0.2, 0.05;
  map_from_odom.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.2, 0.3, 1.0).normalized()).toRotationMatrix();

  rosbag::Bag bag(out + ".partial", rosbag::bagmode::Write);
  const ros::Duration image_latency(0.030), tf_latency(0.002);
  {
    tf2_msgs::TFMessage statics;
    const ros::Time stamp(t0);
    statics.transforms.push_back(stamped(base_from_link, "base_link", "camera_link", stamp));
    statics.transforms.push_back(stamped(link_from_optical, "camera_link", "camera_rgb_optical_frame", stamp));
    // Latched, as tf2_ros's static broadcaster publishes it (rosbag record keeps the flag, rosbag play honours it):
    // a subscriber that connects after the one message still gets it. Without it, a recorder that connected late
    // under load missed the bag's only /tf_static message (documented_commands, 2026-12-21).
    // A connection header given to Bag::write is stored as it is: the type fields too, as a recorder stores them.
    const auto header = boost::make_shared<ros::M_string>();
    (*header)["type"] = ros::message_traits::datatype(statics);
    (*header)["md5sum"] = ros::message_traits::md5sum(statics);
    (*header)["message_definition"] = ros::message_traits::definition(statics);
    (*header)["callerid"] = "/static_transform_publisher";
    (*header)["latching"] = "1";
    bag.write("/tf_static", stamp, statics, header);
  }
  // tf: odometry at 50 Hz (7 ms after the image clock), the SLAM's correction at 10 Hz.
  const double duration_s = (n - 1) / rate;
  for (double t = 0.007; t <= duration_s + 0.05; t += 0.02) {
    const double s = t * rate;
    if (!tracking(s)) continue;
    const Isometry3d map_from_camera = poseAt(truth, s);
    const Isometry3d odom_from_base = map_from_odom.inverse() * map_from_camera * base_from_camera.inverse();
    tf2_msgs::TFMessage m;
    const ros::Time stamp(t0 + t);
    m.transforms.push_back(stamped(odom_from_base, "odom", "base_link", stamp));
    bag.write("/tf", stamp + tf_latency, m);
  }
  for (double t = 0.013; t <= duration_s + 0.2; t += 0.1) {
    tf2_msgs::TFMessage m;
    const ros::Time stamp(t0 + t);
    m.transforms.push_back(stamped(map_from_odom, "map", "odom", stamp));
    bag.write("/tf", stamp + tf_latency, m);
  }
  btrf::ros::FrameMessageOptions color_options;
  color_options.color_encoding = "rgb8";
  for (int i = 0; i < n; ++i) {
    const btrf::RgbdFrame frame = dataset.load(posed[i]);
    std_msgs::Header header;
    header.stamp = ros::Time(frameTime(i));
    header.frame_id = "camera_rgb_optical_frame";
    header.seq = i;
    btrf::ros::FrameMessages msgs = btrf::ros::frameToMessages(frame, header, color_options);
    msgs.depth.header.stamp = header.stamp + ros::Duration(0.004);
    bag.write("/camera/rgb/image_rect_color", header.stamp + image_latency, msgs.color);
    bag.write("/camera/rgb/camera_info", header.stamp + image_latency, msgs.info);
    bag.write("/camera/depth_registered/image_raw", msgs.depth.header.stamp + image_latency, msgs.depth);
    if (gt_tf) {
      tf2_msgs::TFMessage m;
      m.transforms.push_back(stamped(truth[i], "map_gt", "camera_gt", header.stamp));
      bag.write("/tf", header.stamp + tf_latency, m);
    }
    if (i % 50 == 0) std::fprintf(stderr, "slam_bag_writer: %d / %d frames\n", i, n);
  }
  bag.close();
  std::rename((out + ".partial").c_str(), out.c_str());
  std::fprintf(stderr, "slam_bag_writer: %s: %d frames, %zu lost\n", out.c_str(), n, lost_names.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "slam_bag_writer: " << e.what() << "\n";
    return 1;
  }
}
