#pragma once
// One function that opens any model file (RGB-D or RGB-only, told apart by the file's magic) and returns the
// pipeline that runs it.
#include <memory>
#include <string>
#include <vector>

#include "btrf/geometry/pose.h"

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

// Several models as one relocalizer (pipeline/model_set.h): each opened by openRelocalizer, named by its file name
// without .btrf, placed in the set's map frame by the placement file beside it (placementPathFor; identity without
// one). One path: that model alone, as openRelocalizer. Throws btrf::Error naming the file at fault.
std::shared_ptr<const Relocalizer> openModels(const std::vector<std::string>& paths, const PipelineOptions& options);
// "a.btrf,b.btrf" -> {"a.btrf", "b.btrf"} (the node's model parameter; empty parts dropped).
std::vector<std::string> splitModelList(const std::string& list);

// The placement beside a model: MODEL without .btrf + .placement.yaml, one line
//   map_from_model: [x, y, z, qx, qy, qz, qw]
// (metres, the quaternion of the rotation; '#' starts a comment). Throws btrf::Error on a malformed file.
std::string placementPathFor(const std::string& model_path);
Pose readPlacement(const std::string& path);
// The 7 numbers of a placement ("x, y, z, qx, qy, qz, qw", brackets and commas optional); `what` names the source
// in the error (btrf::Error).
Pose parsePlacement(const std::string& text, const std::string& what);
// The placement of a model: readPlacement of the file beside it, identity without one.
Pose placementOf(const std::string& model_path);
void writePlacement(const std::string& path, const Pose& map_from_model);

}  // namespace btrf
