#pragma once
// The model file: binary, little-endian, in the container of btrf/io/sealed_file.h.
//   bytes 0-7   magic "BTRFMODL"
//   bytes 8-11  format version (uint32, currently 8; 1 to 7 are still read)
//   bytes 12-15 reserved (0)
//   bytes 16-23 payload size in bytes (uint64)
//   payload     training options, camera model, pose calibration (version 3: tree_codec.h's record, with
//               fitted_inlier_ratio_p5 since version 4, fitted_inliers_p5 since 5; older files get
//               PoseCalibration::defaultFit()), since version 6 the depth registration (u8 0: none; 1: the depth
//               camera, tree_codec.h's camera record, then the colour-from-depth translation, 3 x f64), since version 7
//               the keypoint map (forest/keypoint_map.h: u32 count, then per point 3 x f32 and 128 x u8), since version
//               8 a u8 (1: the calibration was fitted on map-refined poses, Forest::calibratedWithMapRefinement;
//               written 0), trees (nodes, leaves, leaf descriptors: version 2 stores the 60 quantized int8 values of
//               tree.h, version 1 stored 60 floats and is quantized on load)
//   last 8      checksum of the payload (FNV-1a over 64-bit words, see payloadChecksum)
// Every count is checked against the bytes left before anything is allocated; a truncated, corrupted or
// future-version file is rejected with a btrf::Error that says which.
#include <cstdint>
#include <string>
#include <vector>

#include "btrf/forest/forest.h"
#include "btrf/io/sealed_file.h"  // payloadChecksum

namespace btrf {

constexpr uint32_t kModelFormatVersion = 8;
// Bytes of the version 6 registration record when the model has none (the u8 flag).
constexpr size_t kNoRegistrationBytes = 1;
// Bytes of the version 7 keypoint map when the model has none (the u32 count).
constexpr size_t kNoKeypointMapBytes = 4;
// Bytes of the version 8 flag after the keypoint map (Forest::calibratedWithMapRefinement, u8 0 or 1).
constexpr size_t kMapRefinementFlagBytes = 1;

std::vector<uint8_t> serializeForest(const Forest& forest);
Forest deserializeForest(const std::vector<uint8_t>& bytes, const std::string& source = "model");

// Writes atomically (a temporary file beside the target, then rename): a failed write leaves any existing
// file untouched. Throws btrf::Error.
void saveForest(const Forest& forest, const std::string& path);
Forest loadForest(const std::string& path);

}  // namespace btrf
