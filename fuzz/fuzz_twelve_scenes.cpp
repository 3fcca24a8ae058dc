// libFuzzer target: the 12-Scenes info.txt (intrinsics, sizes, depth shift), through btrf::openDataset and
// Dataset::load, with two frames in DIR/data.
#include <cstdint>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "fuzz_datasets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const btrf_fuzz::fs::path dir = [] {
    const btrf_fuzz::fs::path d = btrf_fuzz::scratchDir() / "twelve";
    btrf_fuzz::writeFrame(d / "data", "frame-000000");
    btrf_fuzz::writeFrame(d / "data", "frame-000001");
    return d;
  }();
  btrf_fuzz::writeFile(dir / "info.txt", data, size);
  btrf::DatasetOptions options;
  options.format = btrf::DatasetFormat::TwelveScenes;
  try {
    const btrf::Dataset dataset = btrf::openDataset(dir.string(), options);
    dataset.camera.validate();
    for (size_t i = 0; i < dataset.frames.size(); ++i) (void)dataset.load(i);
  } catch (const btrf::Error&) {
  }
  return 0;
}
