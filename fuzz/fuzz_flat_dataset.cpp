// libFuzzer target: the intrinsics file and a pose file of a flat folder, through btrf::openDataset and
// Dataset::load. Input: camera-intrinsics.txt, a NUL byte, frame-000000.pose.txt.
#include <cstdint>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "fuzz_datasets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const btrf_fuzz::fs::path dir = [] {
    const btrf_fuzz::fs::path d = btrf_fuzz::scratchDir() / "flat_intrinsics";
    btrf_fuzz::writeFrame(d, "frame-000000");
    btrf_fuzz::writeFrame(d, "frame-000001");
    return d;
  }();
  const std::vector<std::string> files = btrf_fuzz::splitAtNul(data, size, 2);
  btrf_fuzz::writeFile(dir / "camera-intrinsics.txt", files[0]);
  btrf_fuzz::writeFile(dir / "frame-000000.pose.txt", files[1]);
  btrf::DatasetOptions options;
  options.format = btrf::DatasetFormat::Flat;
  try {
    const btrf::Dataset dataset = btrf::openDataset(dir.string(), options);
    dataset.camera.validate();
    for (size_t i = 0; i < dataset.frames.size(); ++i) (void)dataset.load(i);
  } catch (const btrf::Error&) {
  }
  return 0;
}
