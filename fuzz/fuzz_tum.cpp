// libFuzzer target: the TUM RGB-D lists (rgb.txt, depth.txt, groundtruth.txt and their association), through
// btrf::openDataset. Input: rgb.txt, NUL, depth.txt, NUL, groundtruth.txt (images rgb/1.000000.png,
// rgb/1.500000.png, depth/1.000000.png, depth/1.500000.png exist).
#include <cstdint>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "fuzz_datasets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const btrf_fuzz::fs::path dir = btrf_fuzz::tumDir();
  const std::vector<std::string> files = btrf_fuzz::splitAtNul(data, size, 3);
  btrf_fuzz::writeFile(dir / "rgb.txt", files[0]);
  btrf_fuzz::writeFile(dir / "depth.txt", files[1]);
  btrf_fuzz::writeFile(dir / "groundtruth.txt", files[2]);
  btrf::DatasetOptions options;
  options.format = btrf::DatasetFormat::Tum;
  try {
    const btrf::Dataset dataset = btrf::openDataset(dir.string(), options);
    if (dataset.frames.empty()) __builtin_trap();
    (void)dataset.load(0);
  } catch (const btrf::Error&) {
  }
  return 0;
}
