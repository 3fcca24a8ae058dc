#include "btrf/forest/leaf_statistics.h"

#include "btrf/geometry/depth.h"

namespace btrf {

void sampleLabelledPixels(const RgbdFrame& frame, const Eigen::Matrix4d& world_from_camera, int n,
                          std::mt19937_64* rng, std::vector<LabelledPixel>* out) {
  std::uniform_int_distribution<int> du(0, frame.depth.cols - 1), dv(0, frame.depth.rows - 1);
  const long attempts = 50L * n;
  int added = 0;
  for (long a = 0; a < attempts && added < n; ++a) {
    const int u = du(*rng), v = dv(*rng);
    const float d = frame.depth.at<float>(v, u);
    if (!isValidDepth(d)) continue;
    LabelledPixel s;
    s.pixel = {static_cast<uint16_t>(u), static_cast<uint16_t>(v), d};
    const Eigen::Vector3d pc = frame.camera.unproject(u, v, d);
    s.label = (world_from_camera.topLeftCorner<3, 3>() * pc + world_from_camera.topRightCorner<3, 1>()).cast<float>();
    out->push_back(s);
    ++added;
  }
}

}  // namespace btrf
