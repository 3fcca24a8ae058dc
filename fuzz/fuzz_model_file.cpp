// libFuzzer target: the model file reader (btrf::deserializeForest, what loadForest runs on a file's bytes).
// Input: one flag byte, then the file. Flag bit 0 set: the harness reseals the file (payload size in the
// header and the checksum are recomputed; the input then carries no checksum of its own), so that mutations
// reach the payload parser instead of stopping at the checksum. A model that loads is then used: every
// tree is walked for a few pixels (plain descent and backtracking), which must not read out of bounds.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::vector<uint8_t> bytes = btrf_fuzz::modelFileInput(data, size);
  btrf::Forest forest;
  try {
    forest = btrf::deserializeForest(bytes, "fuzz");
  } catch (const btrf::Error&) {
    return 0;  // rejected with a reason: the expected outcome for almost every input
  }
  // A 16x12 image; the camera of the file may be any size, prediction only needs pixels inside the image.
  cv::Mat color(12, 16, CV_8UC3);
  for (int i = 0; i < color.rows * color.cols * 3; ++i) color.data[i] = static_cast<uint8_t>(i * 37);
  std::vector<btrf::PixelSample> pixels;
  for (uint16_t v = 0; v < 12; v += 5)
    for (uint16_t u = 0; u < 16; u += 5) pixels.push_back(btrf::PixelSample{u, v, 0.5f + 0.25f * u});
  for (int max_leaves : {1, 8}) {
    btrf::PredictionOptions options;
    options.max_leaves = max_leaves;
    options.threads = 1;
    std::vector<btrf::TreePrediction> out;
    forest.predict(color, pixels, options, &out);
    if (out.size() != pixels.size() * forest.numTrees()) __builtin_trap();
  }
  return 0;
}
