// libFuzzer target: the text matrix readers, btrf::readMatrix4 (7-Scenes / flat pose.txt) and
// btrf::readMatrix3 (camera-intrinsics.txt), on the same bytes written to a file.
#include <cstdint>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = btrf_fuzz::scratchDir() / "frame-000000.pose.txt";
  btrf_fuzz::writeFile(path, data, size);
  try {
    (void)btrf::readMatrix4(path.string());
  } catch (const btrf::Error&) {
  }
  try {
    (void)btrf::readMatrix3(path.string());
  } catch (const btrf::Error&) {
  }
  return 0;
}
