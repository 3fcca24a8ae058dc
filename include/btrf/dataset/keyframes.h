#pragma once
// Keyframes chosen by motion: a frame is kept when the camera moved at least `distance_m` or turned at least
// `angle_deg` since the last kept frame (the first frame is always kept). Both 0: every frame is kept.
// Used by btrf_train --bag, btrf_bag_to_dataset and the node's live learning.
#include <optional>

#include <Eigen/Core>

namespace btrf {

struct KeyframeOptions {
  double distance_m = 0.05;
  double angle_deg = 5.0;
  void validate() const;  // throws btrf::Error on negative or non-finite values
};

class KeyframeSelector {
 public:
  explicit KeyframeSelector(KeyframeOptions options = {});
  // True when the frame at `world_from_camera` is a keyframe; it then becomes the reference for the next.
  bool accept(const Eigen::Matrix4d& world_from_camera);
  void reset() { last_.reset(); }

 private:
  KeyframeOptions options_;
  std::optional<Eigen::Matrix4d> last_;
};

}  // namespace btrf
