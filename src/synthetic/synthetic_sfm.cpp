#include "btrf/synthetic/synthetic_sfm.h"

#include <cmath>
#include <cstdio>

#include "btrf/geometry/depth.h"

namespace btrf {

SfmModel syntheticSfmModel(const SyntheticScene& scene, const SiftOptions& sift) {
  SfmModel model;
  SfmCamera cam;
  cam.pinhole = scene.camera();
  model.cameras[1] = cam;
  std::vector<int> train;
  for (int i = 0; i < scene.frameCount(); ++i)
    if (scene.isTraining(i)) train.push_back(i);
  std::vector<RgbdFrame> frames(train.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (long k = 0; k < static_cast<long>(train.size()); ++k) frames[k] = scene.render(train[k]);
  for (size_t k = 0; k < train.size(); ++k) {
    SfmImage im;
    char name[64];
    std::snprintf(name, sizeof(name), "frame-%06d.color.png", train[k]);
    im.name = name;
    im.camera = 1;
    im.camera_from_world = poseFromMatrix(frames[k].world_from_camera).inverse();
    model.images.push_back(im);
  }
  for (size_t k = 0; k < train.size(); ++k) {
    const RgbdFrame& f = frames[k];
    const SiftKeypoints kp = detectRootSift(f.color, sift);
    const Pose world_from_camera = poseFromMatrix(f.world_from_camera);
    for (const Eigen::Vector2f& px : kp.pixels) {
      const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
      if (u < 0 || v < 0 || u >= f.depth.cols || v >= f.depth.rows) continue;
      const float d = f.depth.at<float>(v, u);
      if (!isValidDepth(d)) continue;
      const int64_t id = static_cast<int64_t>(model.points.size()) + 1;
      const Eigen::Vector3d world = world_from_camera * cam.pinhole.unproject(px.x(), px.y(), d);
      model.points[id] = world;
      for (size_t j = 0; j < train.size(); ++j) {
        SfmImage& im = model.images[j];
        if (j == k) {
          im.keypoints.push_back(px.cast<double>());
          im.point_ids.push_back(id);
          continue;
        }
        const Eigen::Vector3d c = im.camera_from_world * world;
        if (!(c.z() > 0.1)) continue;
        const Eigen::Vector2d p = cam.pinhole.project(c);
        const int pu = static_cast<int>(std::lround(p.x())), pv = static_cast<int>(std::lround(p.y()));
        if (pu < 0 || pv < 0 || pu >= f.depth.cols || pv >= f.depth.rows) continue;
        const float dj = frames[j].depth.at<float>(pv, pu);
        if (!isValidDepth(dj) || std::fabs(dj - c.z()) > 0.02 * c.z()) continue;  // occluded
        im.keypoints.push_back(p);
        im.point_ids.push_back(id);
      }
    }
  }
  return model;
}

}  // namespace btrf
