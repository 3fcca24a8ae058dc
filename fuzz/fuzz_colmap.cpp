// libFuzzer target: a COLMAP text model (cameras.txt, images.txt, points3D.txt), through btrf::readColmapText
// as btrf_train --colmap reads it, then what the RGB training does with it (projectObservations, undistort)
// and a write-read round trip. Input: cameras.txt, NUL, images.txt, NUL, points3D.txt.
#include <cstdint>

#include "btrf/dataset/colmap.h"
#include "btrf/error.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const btrf_fuzz::fs::path dir = btrf_fuzz::scratchDir() / "colmap";
  static const btrf_fuzz::fs::path back = btrf_fuzz::scratchDir() / "colmap_back";
  const std::vector<std::string> files = btrf_fuzz::splitAtNul(data, size, 3);
  btrf_fuzz::writeFile(dir / "cameras.txt", files[0]);
  btrf_fuzz::writeFile(dir / "images.txt", files[1]);
  btrf_fuzz::writeFile(dir / "points3D.txt", files[2]);
  btrf::SfmModel model;
  try {
    model = btrf::readColmapText(dir.string());
  } catch (const btrf::Error&) {
    return 0;
  }
  // What loads is consistent: every image has a known camera, one point id per keypoint, valid intrinsics.
  for (const btrf::SfmImage& im : model.images) {
    if (im.keypoints.size() != im.point_ids.size()) __builtin_trap();
    const btrf::SfmCamera& cam = model.camera(im);  // a btrf::Error here escapes: the reader let it through
    cam.pinhole.validate();
    (void)btrf::projectObservations(model, im);
    const double w = cam.pinhole.width, h = cam.pinhole.height;
    for (const Eigen::Vector2d p : {Eigen::Vector2d(0, 0), Eigen::Vector2d(w, h), Eigen::Vector2d(w / 2, h / 2)})
      (void)cam.undistort(p);
  }
  // The writer's output reads back into the same model (btrf_make_synthetic --colmap, then btrf_train).
  btrf::writeColmapText(model, back.string());
  const btrf::SfmModel again = btrf::readColmapText(back.string());
  if (again.cameras.size() != model.cameras.size() || again.images.size() != model.images.size() ||
      again.points.size() != model.points.size())
    __builtin_trap();
  return 0;
}
