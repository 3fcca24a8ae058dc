#pragma once
// One function that opens any model file (RGB-D or RGB-only, told apart by the file's magic) and returns the
// pipeline that runs it.
#include <memory>
#include <string>

#include "btrf/pipeline/relocalizer.h"

namespace btrf {

// Throws btrf::Error (missing, corrupt or unknown file; invalid options) with the path in the message.
// sift_path (optional): an RGB model of the same scene whose SIFT forest joins an RGB-D model (RgbdRelocalizer's
// sift); an error with an RGB model at path or an RGB-D one at sift_path. Without it, an RGB-D model takes the
// SIFT forest beside it (siftForestPathFor(path), written by btrf_train --sift-forest 1) when there is one.
// The SIFT forest's file beside an RGB-D model: MODEL without .btrf + .sift.btrf (as the map's .map.pcd).
std::string siftForestPathFor(const std::string& model_path);

std::shared_ptr<const Relocalizer> openRelocalizer(const std::string& path, const PipelineOptions& options,
                                                   const std::string& sift_path = "");

}  // namespace btrf
