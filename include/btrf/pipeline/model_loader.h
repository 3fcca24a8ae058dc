#pragma once
// One function that opens any model file (RGB-D or RGB-only, told apart by the file's magic) and returns the
// pipeline that runs it.
#include <memory>
#include <string>

#include "btrf/pipeline/relocalizer.h"

namespace btrf {

// Throws btrf::Error (missing, corrupt or unknown file; invalid options) with the path in the message.
// sift_path (optional): an RGB model of the same scene whose SIFT forest joins an RGB-D model's correspondences
// (RgbdRelocalizer's sift); an error with an RGB model at path or an RGB-D one at sift_path.
std::shared_ptr<const Relocalizer> openRelocalizer(const std::string& path, const PipelineOptions& options,
                                                   const std::string& sift_path = "");

}  // namespace btrf
