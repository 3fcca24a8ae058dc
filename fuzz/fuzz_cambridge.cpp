// libFuzzer target: a Cambridge Landmarks split file (DIR/dataset_train.txt), through btrf::openCambridge as
// btrf_evaluate --cambridge reads it. The images are not loaded (their names come from the input). Input:
// the split file.
#include <cmath>
#include <cstdint>

#include "btrf/dataset/cambridge.h"
#include "btrf/error.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const btrf_fuzz::fs::path dir = btrf_fuzz::scratchDir() / "cambridge";
  btrf_fuzz::writeFile(dir / "dataset_train.txt", data, size);
  btrf::CameraModel camera;
  camera.fx = camera.fy = 1670;
  camera.cx = 960;
  camera.cy = 540;
  camera.width = 1920;
  camera.height = 1080;
  try {
    const btrf::Dataset dataset = btrf::openCambridge(dir.string(), "train", camera);
    for (const btrf::FrameRecord& f : dataset.frames) {
      if (!f.has_pose || f.name.empty()) __builtin_trap();
      // A rotation: R^T R = I (the reader normalises the quaternion).
      const Eigen::Matrix3d r = f.world_from_camera.topLeftCorner<3, 3>();
      if (!((r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 1e-6)) __builtin_trap();
      if (!f.world_from_camera.allFinite()) __builtin_trap();
    }
  } catch (const btrf::Error&) {
  }
  return 0;
}
