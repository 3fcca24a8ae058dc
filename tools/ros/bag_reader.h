#pragma once
// Training frames from a recording that the package did not write: a camera driver's colour, depth and
// camera_info, and the camera pose that a SLAM stack (or any localization) published on /tf while it tracked.
//
// The pose of each colour image is map_frame <- camera_frame from tf, through any chain of frames, interpolated
// at the image stamp (tf2's interpolation of each link). An image is skipped, and counted, when a link would be
// extrapolated (the stamp is before the first or after the last sample), when the two samples of a moving link
// around the stamp are more than max_tf_gap_s apart (the SLAM lost tracking there), when no depth image lies
// within max_depth_offset_s, or when the camera has not moved enough since the last keyframe. Depth as the node
// reads it (16UC1 millimetres or 32FC1 metres, REP-118; compressedDepth PNG), colour in any encoding the node
// takes, or sensor_msgs/CompressedImage (jpeg, png).
//
// Used by btrf_train --bag and btrf_bag_to_dataset; BagTf by btrf_evaluate_bag for ground truth.
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <ros/time.h>

#include "btrf/dataset/keyframes.h"
#include "btrf/geometry/camera.h"
#include "btrf/geometry/frame.h"

namespace rosbag {
class Bag;
}

namespace btrf {
namespace bag {

struct BagReaderOptions {
  // The defaults match relocalizer.launch and the openni2 / freenect drivers' registered-depth names.
  std::string rgb_topic = "/camera/rgb/image_rect_color";
  std::string depth_topic = "/camera/depth_registered/image_raw";
  std::string info_topic = "/camera/rgb/camera_info";
  std::string map_frame = "map";
  std::string camera_frame;          // empty: the colour image's header.frame_id
  double max_tf_gap_s = 0.25;        // widest spacing of two tf samples to interpolate between
  double max_depth_offset_s = 0.02;  // colour and depth stamps at most this far apart
  // 0 / 0 (the default): every image with a pose. Chosen by cross-validation on redkitchen train.txt frames
  // (docs/slam.md): any motion threshold that dropped frames lost accuracy; training samples images per tree
  // anyway. Set them (or max_keyframes) to bound memory on long recordings.
  KeyframeOptions keyframes{0.0, 0.0};
  int64_t max_keyframes = 0;         // 0: no cap; else the reader stops after this many (memory bound)
  void validate() const;             // throws btrf::Error
};

struct BagReadSummary {
  int64_t images = 0;     // colour images on rgb_topic
  int64_t keyframes = 0;  // kept
  int64_t no_camera_info = 0, no_depth = 0, no_tf_chain = 0, extrapolated = 0, tf_gap = 0, not_keyframe = 0,
          bad_image = 0, over_cap = 0;
  std::string first_bad_image;  // why the first bad image was bad
  std::string depth_frame_note;  // non-empty when depth and colour frame_ids differ (unregistered depth?)
  // One line per count, for a user.
  std::string text() const;
};

struct BagFrames {
  CameraModel camera;            // from camera_info (the first one; frames with another K are bad images)
  std::string camera_frame;      // the frame the poses are of
  std::vector<RgbdFrame> frames;  // keyframes, in time order, has_pose and world_from_camera = map <- camera
  std::vector<int64_t> image_index;  // each keyframe's position among the bag's colour images (0-based)
  std::vector<double> stamps;        // each keyframe's header stamp, seconds
};

// Called now and then while reading: fraction of the bag's messages read, the counts so far.
using BagProgress = std::function<void(double fraction, const BagReadSummary& so_far)>;

// Reads the keyframes of a bag. Throws btrf::Error when the bag cannot be opened, lacks one of the topics, or
// gives no keyframe at all (the message says which counts explain it).
BagFrames readBagFrames(const std::string& path, const BagReaderOptions& options, BagReadSummary* summary,
                        const BagProgress& progress = {});

// Writes the keyframes as a flat folder (flat_writer.h; frame numbers = the images' positions in the bag, so
// frame-000123 is the bag's 124th colour image) plus DIR/timestamps.txt ("frame-000123 STAMP" per line). Writes
// into DIR.partial and renames it when complete; refuses an existing DIR unless `replace` (then the old folder is
// removed only after the new one is complete).
void writeBagDataset(const BagFrames& frames, const std::string& dir, bool replace);

// Every transform of a bag's /tf and /tf_static, for lookups at any stamp.
class BagTf {
 public:
  explicit BagTf(const rosbag::Bag& bag);
  ~BagTf();
  BagTf(const BagTf&) = delete;
  BagTf& operator=(const BagTf&) = delete;

  enum class Status { Ok, NoChain, Extrapolated, Gap };
  // parent <- child at `stamp`, interpolated (the pose of `child` in `parent`); *status says why not.
  std::optional<Eigen::Matrix4d> lookup(const std::string& parent, const std::string& child, const ::ros::Time& stamp,
                                        double max_gap_s, Status* status, std::string* why = nullptr) const;
  size_t transforms() const;  // samples read

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace bag
}  // namespace btrf
