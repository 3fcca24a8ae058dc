// libFuzzer target: a VisualSfM NVM_V3 model (Cambridge Landmarks' reconstruction.nvm), through btrf::readNvm
// as btrf_train --nvm reads it: once with a 1 x 1 image for the image names, then with the image size;
// then projectObservations on every image. Input: the .nvm file.
#include <cstdint>

#include "btrf/dataset/cambridge.h"
#include "btrf/error.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const btrf_fuzz::fs::path path = btrf_fuzz::scratchDir() / "reconstruction.nvm";
  btrf_fuzz::writeFile(path, data, size);
  btrf::SfmModel model;
  try {
    const btrf::SfmModel names = btrf::readNvm(path.string(), 1, 1);
    model = btrf::readNvm(path.string(), 1920, 1080);
    if (names.images.size() != model.images.size()) __builtin_trap();
  } catch (const btrf::Error&) {
    return 0;
  }
  if (model.cameras.size() != model.images.size()) __builtin_trap();
  for (const btrf::SfmImage& im : model.images) {
    if (im.keypoints.size() != im.point_ids.size()) __builtin_trap();
    model.camera(im).pinhole.validate();  // a btrf::Error here escapes: the reader let it through
    (void)btrf::projectObservations(model, im);
  }
  return 0;
}
