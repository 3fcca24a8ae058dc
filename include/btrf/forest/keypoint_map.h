#pragma once
// The RGB-D model's keypoint map: the SIFT keypoints of the training keyframes, each with its scene coordinate
// (the keyframe's depth at the keypoint, through its pose) and its RootSIFT descriptor. At query time the
// keypoints of a frame are matched to it directly (rgb/keypoint_matching.h) and lifted to 3-D with the query
// depth: scale- and rotation-invariant matches reach views that the forest's pixel comparisons do not
// (docs/results.md, "Keypoints matched to the training keyframes"). Stored in the model file from format 7.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace btrf {

constexpr int kKeypointDescriptorSize = 128;       // RootSIFT as is
constexpr float kKeypointDescriptorScale = 255.f;  // stored value = round(component x scale); components in [0, 1]

struct KeypointMap {
  std::vector<Eigen::Vector3f> positions;  // metres, world frame
  std::vector<uint8_t> descriptors;        // positions.size() x kKeypointDescriptorSize
  bool empty() const { return positions.empty(); }
  size_t size() const { return positions.size(); }
  // Throws btrf::Error when the sizes disagree or a position is not finite.
  void validate() const;
};

}  // namespace btrf
