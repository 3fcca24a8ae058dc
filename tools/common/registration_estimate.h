#pragma once
// The depth-to-colour registration of a dataset estimated from its images (geometry/depth_registration.h):
// btrf_register_depth prints it, btrf_train --register-depth auto (the default) adopts it.
#include <algorithm>
#include <vector>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/geometry/depth_registration.h"

namespace btrf {
namespace cli {

// An estimate is adopted when its edge alignment beats reading the depth at the same pixel by this much (on
// 7-Scenes redkitchen 0.63 against 0.49; on a registered scene the two are equal).
constexpr double kMinRegistrationGain = 0.05;

// estimateDepthRegistration on `frames` frames with depth, evenly spread over the dataset's (its split's) frames.
inline DepthRegistrationEstimate estimateDatasetRegistration(const Dataset& dataset, int frames,
                                                             const DepthRegistrationSearch& search = {}) {
  std::vector<size_t> with_depth;
  for (size_t i = 0; i < dataset.frames.size(); ++i)
    if (!dataset.frames[i].depth_path.empty()) with_depth.push_back(i);
  if (with_depth.empty()) throw Error(dataset.root + ": no frame with a depth image");
  const size_t n = std::min(with_depth.size(), static_cast<size_t>(std::max(frames, 1)));
  std::vector<cv::Mat> colour, depth;
  for (size_t k = 0; k < n; ++k) {
    const RgbdFrame f = dataset.load(with_depth[k * with_depth.size() / n]);
    colour.push_back(f.color);
    depth.push_back(f.depth);
  }
  return estimateDepthRegistration(colour, depth, dataset.camera, search);
}

}  // namespace cli
}  // namespace btrf
