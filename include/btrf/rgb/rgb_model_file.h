#pragma once
// The RGB model file: binary, little-endian, in the container of btrf/io/sealed_file.h (its own magic).
//   bytes 0-7   magic "BTRFRGBM"
//   bytes 8-11  format version (uint32, currently 5; 1 to 4 are still read)
//   bytes 12-15 reserved (0)
//   bytes 16-23 payload size in bytes (uint64)
//   payload     training options (with the SIFT options), colour camera, pose calibration (version 2: the
//               record of forest/tree_codec.h, with fitted_inlier_ratio_p5 since version 4, fitted_inliers_p5 since 5; version 1 files get
//               PoseCalibration::defaultFit()), descriptor projection (dims, then
//               128 means and dims x 128 basis values, or nothing for the 128-d identity), the point map
//               (version 3: count u64, count x 3 f32 positions, count x dims int8 descriptors; older files
//               have none and relocalize without the guided stage), trees
//               (nodes: dim u16, threshold f32, child i32; leaves: position 3 x f32, spread f32, count u32;
//               leaf descriptors: leaves x dims int8)
//   last 8      checksum of the payload (btrf::payloadChecksum)
// Every count is checked against the bytes left before anything is allocated; a truncated, corrupted or
// future-version file is rejected with a btrf::Error that says which.
#include <cstdint>
#include <string>
#include <vector>

#include "btrf/rgb/rgb_forest.h"

namespace btrf {

constexpr uint32_t kRgbModelFormatVersion = 5;

std::vector<uint8_t> serializeRgbForest(const RgbForest& forest);
RgbForest deserializeRgbForest(const std::vector<uint8_t>& bytes, const std::string& source = "model");
void saveRgbForest(const RgbForest& forest, const std::string& path);  // atomic (temporary file, rename)
RgbForest loadRgbForest(const std::string& path);

// True when the file starts with the RGB model magic (false for an RGB-D model or an unreadable file).
bool isRgbModelFile(const std::string& path);

}  // namespace btrf
