// libFuzzer target: split lists (btrf::openDataset with DatasetOptions::split_file). Input: one byte that
// picks the layout the split applies to (7-Scenes, flat, TUM), then the split file.
#include <cstdint>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "fuzz_datasets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const btrf_fuzz::fs::path dirs[3] = {btrf_fuzz::sevenScenesDir(), btrf_fuzz::flatDir(),
                                              btrf_fuzz::tumDir()};
  static const btrf::DatasetFormat formats[3] = {btrf::DatasetFormat::SevenScenes, btrf::DatasetFormat::Flat,
                                                 btrf::DatasetFormat::Tum};
  const int which = data[0] % 3;
  const auto split = btrf_fuzz::scratchDir() / "split.txt";
  btrf_fuzz::writeFile(split, data + 1, size - 1);
  btrf::DatasetOptions options;
  options.format = formats[which];
  options.split_file = split.string();
  try {
    const btrf::Dataset dataset = btrf::openDataset(dirs[which].string(), options);
    if (dataset.frames.empty()) __builtin_trap();  // a split that selects nothing must be an error
  } catch (const btrf::Error&) {
  }
  return 0;
}
