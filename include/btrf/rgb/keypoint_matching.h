#pragma once
// The RGB-D model's keypoint map (forest/keypoint_map.h): built from the training keyframes, and matched
// directly by a query frame's SIFT keypoints (a kd-tree over the map's RootSIFT descriptors, cv::flann, with
// Lowe's ratio test against the nearest descriptor of another 3-D point). Retrieval-free direct 2D-3D matching
// as in Sattler et al. (Active Search) and COLMAP's localizer; here each match is lifted to 3-D with the query
// depth and the pose comes from Kabsch in RANSAC (pipeline/rgbd_relocalizer.h).
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/flann.hpp>

#include "btrf/dataset/keyframes.h"
#include "btrf/forest/keypoint_map.h"
#include "btrf/geometry/frame.h"
#include "btrf/rgb/sift_features.h"

namespace btrf {

struct KeypointMapOptions {
  // The map's frames: keyframes by motion (the package's keyframe rule, 5 cm or 5 deg since the last kept one).
  KeyframeOptions keyframes;
  SiftOptions sift;
  double max_depth_step = 0.05;  // a keypoint whose 3x3 depth neighbourhood varies more (relative) is skipped
  void validate() const;         // throws btrf::Error
};

// The keypoints of the keyframes among `frames` (in order; frames without pose or depth are skipped) with their
// world points: frame.world_from_camera times the frame's depth at the keypoint, through frame.camera (depth
// registered to colour). `progress` (may be null) is called with (frames done, frames) per frame.
KeypointMap buildKeypointMap(const std::vector<RgbdFrame>& frames, const KeypointMapOptions& options,
                             const std::function<void(size_t, size_t)>& progress = nullptr);

struct KeypointMatch {
  int keypoint;  // index into the query's keypoints
  int point;     // index into the map
};

class KeypointMatcher {
 public:
  // Starts building the kd-tree in a thread of its own (about a second for 100 000 points, 0.25 s for the demo's
  // 25 000): a model loads without waiting for it, and the first match() waits for it instead (the keypoint stage
  // runs only where the forest gives no pose). Throws btrf::Error for an empty or invalid map.
  explicit KeypointMatcher(std::shared_ptr<const KeypointMap> map);
  ~KeypointMatcher();  // waits for the build
  KeypointMatcher(const KeypointMatcher&) = delete;
  KeypointMatcher& operator=(const KeypointMatcher&) = delete;
  const KeypointMap& map() const { return *map_; }
  // Each query descriptor (N x 128 CV_32F RootSIFT rows) against the map: the nearest map descriptor is a match
  // when it is nearer than `ratio` times the nearest one of a point more than `distinct_m` away (among the
  // `neighbours` nearest). Safe to call from several threads.
  std::vector<KeypointMatch> match(const cv::Mat& root_sift, float ratio, double distinct_m, int neighbours = 16) const;

 private:
  std::shared_ptr<const KeypointMap> map_;
  cv::Mat descriptors_;  // size x 128 CV_32F, the kd-tree's data
  std::unique_ptr<cv::flann::Index> index_;  // set by the build
  std::shared_future<void> built_;           // the build; get() rethrows what it threw
  mutable std::mutex mutex_;  // cv::flann::Index::knnSearch is not documented thread-safe
};

}  // namespace btrf
