// libFuzzer target: the RGB model file reader (btrf::deserializeRgbForest, what loadRgbForest and the node's
// ~load_model run on an RGB model's bytes). Input as fuzz_model_file's: one flag byte (bit 0: the harness
// reseals the file, so that mutations reach the payload parser), then the file. A model that loads is used:
// descriptors of its size are predicted on every tree (plain descent and backtracking).
#include <cstdint>
#include <vector>

#include "btrf/error.h"
#include "btrf/rgb/rgb_model_file.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::vector<uint8_t> bytes = btrf_fuzz::modelFileInput(data, size);
  btrf::RgbForest forest;
  try {
    forest = btrf::deserializeRgbForest(bytes, "fuzz");
  } catch (const btrf::Error&) {
    return 0;  // rejected with a reason: the expected outcome for almost every input
  }
  const int dims = forest.dims();
  if (dims < 1 || dims > btrf::kSiftSize) __builtin_trap();
  constexpr int kQueries = 3;
  std::vector<float> descriptors(static_cast<size_t>(kQueries) * dims);
  for (size_t i = 0; i < descriptors.size(); ++i) descriptors[i] = static_cast<float>((i * 37) % 101) / 101.0f - 0.5f;
  for (int max_leaves : {1, 8}) {
    btrf::RgbPredictionOptions options;
    options.max_leaves = max_leaves;
    options.threads = 1;
    std::vector<btrf::RgbPrediction> out;
    forest.predict(descriptors, options, &out);
    if (out.size() != static_cast<size_t>(kQueries) * forest.numTrees()) __builtin_trap();
  }
  return 0;
}
