#include "btrf/forest/keypoint_map.h"

#include "btrf/error.h"

namespace btrf {

void KeypointMap::validate() const {
  if (descriptors.size() != positions.size() * kKeypointDescriptorSize)
    throw Error("keypoint map: " + std::to_string(descriptors.size()) + " descriptor bytes for " +
                std::to_string(positions.size()) + " points");
  for (const Eigen::Vector3f& p : positions)
    if (!p.allFinite()) throw Error("keypoint map: a position is not finite");
}

}  // namespace btrf
