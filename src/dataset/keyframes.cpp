// Keyframe selection by motion (see keyframes.h).
#include "btrf/dataset/keyframes.h"

#include <cmath>
#include <string>

#include "btrf/error.h"
#include "btrf/geometry/pose.h"

namespace btrf {

void KeyframeOptions::validate() const {
  if (!(std::isfinite(distance_m) && distance_m >= 0.0))
    throw Error("keyframe distance must be >= 0 metres (got " + std::to_string(distance_m) + ")");
  if (!(std::isfinite(angle_deg) && angle_deg >= 0.0))
    throw Error("keyframe angle must be >= 0 degrees (got " + std::to_string(angle_deg) + ")");
}

KeyframeSelector::KeyframeSelector(KeyframeOptions options) : options_(options) {
  options_.validate();
}

bool KeyframeSelector::accept(const Eigen::Matrix4d& world_from_camera) {
  if (!world_from_camera.allFinite()) throw Error("keyframe pose holds non-finite values");
  bool keep = !last_ || (options_.distance_m <= 0.0 && options_.angle_deg <= 0.0);
  if (!keep) {
    const PoseError moved = poseError(world_from_camera, *last_);
    keep = (options_.distance_m > 0.0 && moved.translation_m >= options_.distance_m) ||
           (options_.angle_deg > 0.0 && moved.rotation_deg >= options_.angle_deg);
  }
  if (keep) last_ = world_from_camera;
  return keep;
}

}  // namespace btrf
