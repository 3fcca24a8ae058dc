#pragma once
// One function that opens any model file (RGB-D or RGB-only, told apart by the file's magic) and returns the
// pipeline that runs it.
#include <memory>
#include <string>

#include "btrf/pipeline/relocalizer.h"

namespace btrf {

// Throws btrf::Error (missing, corrupt or unknown file; invalid options) with the path in the message.
std::shared_ptr<const Relocalizer> openRelocalizer(const std::string& path, const PipelineOptions& options);

}  // namespace btrf
