#include "btrf/rgb/point_map.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "btrf/error.h"
#include "btrf/geometry/pixel_grid.h"
#include "btrf/ransac/pnp_estimator.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

void GuidedMatchingOptions::validate() const {
  if (!(radius_px >= 0.0) || !std::isfinite(radius_px)) throw Error("guided radius_px must be >= 0");
  if (!(ratio > 0.f && ratio <= 1.f)) throw Error("guided ratio must be in (0, 1]");
  if (!(max_descriptor_distance > 0.f)) throw Error("guided max_descriptor_distance must be positive");
  if (!(distinct_m >= 0.0)) throw Error("guided distinct_m must be >= 0");
  if (!(inlier_px > 0.0) || !std::isfinite(inlier_px)) throw Error("guided inlier_px must be positive");
  if (rounds < 1 || rounds > 10) throw Error("guided rounds must be in [1, 10]");
  if (min_matches < 4) throw Error("guided min_matches must be >= 4");
}

GuidedMatches guidedMatches(const RgbPointMap& map, const std::vector<Eigen::Vector2f>& pixels,
                            const std::vector<float>& descriptors, const CameraModel& camera,
                            const Pose& camera_from_world, const GuidedMatchingOptions& options, double radius_px) {
  GuidedMatches out;
  const int dims = map.dims;
  if (map.empty() || pixels.empty() || radius_px <= 0.0 ||
      descriptors.size() != pixels.size() * static_cast<size_t>(dims))
    return out;
  // Project the map and bucket the points that land in the image.
  const Eigen::Matrix3f r = camera_from_world.linear().cast<float>();
  const Eigen::Vector3f t = camera_from_world.translation().cast<float>();
  std::vector<int> visible;
  std::vector<Eigen::Vector2f> projected;
  for (size_t i = 0; i < map.size(); ++i) {
    const Eigen::Vector3f p = r * map.positions[i] + t;
    if (p.z() < 0.05f) continue;
    const float u = static_cast<float>(camera.fx) * p.x() / p.z() + static_cast<float>(camera.cx);
    const float v = static_cast<float>(camera.fy) * p.y() / p.z() + static_cast<float>(camera.cy);
    if (!(u >= 0.f && v >= 0.f && u < camera.width && v < camera.height)) continue;
    visible.push_back(static_cast<int>(i));
    projected.emplace_back(u, v);
  }
  const PixelGrid grid(std::move(projected), camera.width, camera.height, radius_px);
  const float inv = 1.f / kLeafDescriptorScale;
  const float max_d2 = options.max_descriptor_distance * options.max_descriptor_distance;
  const float ratio2 = options.ratio * options.ratio;
  const float distinct2 = static_cast<float>(options.distinct_m * options.distinct_m);
  for (size_t q = 0; q < pixels.size(); ++q) {
    const Eigen::Vector2f& px = pixels[q];
    const float* d = descriptors.data() + q * dims;
    float best = std::numeric_limits<float>::infinity(), second = best;
    int best_point = -1;
    grid.forEachWithin(px.x(), px.y(), radius_px, [&](int v) {
      const int point = visible[v];
      const int8_t* e = map.descriptors.data() + static_cast<size_t>(point) * dims;
      float d2 = 0.f;
      for (int z = 0; z < dims; ++z) {
        const float diff = d[z] - inv * static_cast<float>(e[z]);
        d2 += diff * diff;
      }
      if (d2 < best) {
        // The old best becomes the second only when it is another point.
        if (best_point >= 0 && (map.positions[best_point] - map.positions[point]).squaredNorm() > distinct2)
          second = best;
        best = d2;
        best_point = point;
      } else if (d2 < second && (map.positions[best_point] - map.positions[point]).squaredNorm() > distinct2) {
        second = d2;
      }
    });
    if (best_point < 0 || best > max_d2 || best > ratio2 * second) continue;
    out.pixels.push_back(px.cast<double>());
    out.world.push_back(map.positions[best_point].cast<double>());
  }
  return out;
}

namespace {

GuidedMatches inliersOf(const GuidedMatches& m, const CameraModel& camera, const Pose& camera_from_world,
                        double inlier_px) {
  GuidedMatches out;
  const double t2 = inlier_px * inlier_px;
  for (size_t i = 0; i < m.world.size(); ++i) {
    const Eigen::Vector3d p = camera_from_world * m.world[i];
    if (p.z() <= 1e-6) continue;
    const Eigen::Vector2d u(camera.fx * p.x() / p.z() + camera.cx, camera.fy * p.y() / p.z() + camera.cy);
    if ((u - m.pixels[i]).squaredNorm() > t2) continue;
    out.pixels.push_back(m.pixels[i]);
    out.world.push_back(m.world[i]);
  }
  return out;
}

}  // namespace

bool guidedRefine(const RgbPointMap& map, const std::vector<Eigen::Vector2f>& pixels,
                  const std::vector<float>& descriptors, const CameraModel& camera,
                  const GuidedMatchingOptions& options, int lm_iterations, Pose* camera_from_world,
                  GuidedMatches* inliers) {
  if (map.empty() || options.radius_px <= 0.0) return false;
  Pose pose = *camera_from_world;
  GuidedMatches kept;
  double radius = options.radius_px;
  for (int round = 0; round < options.rounds; ++round, radius *= 0.5) {
    const GuidedMatches m = guidedMatches(map, pixels, descriptors, camera, pose, options, radius);
    GuidedMatches in = inliersOf(m, camera, pose, options.inlier_px);
    if (static_cast<int>(in.world.size()) < options.min_matches) return false;
    // Refit, re-collect the inliers of all matches at the new pose, refit once more.
    for (int it = 0; it < 2; ++it) {
      Pose refit = pose;
      if (!refinePnp(in.world, in.pixels, camera, lm_iterations, &refit)) return false;
      pose = refit;
      in = inliersOf(m, camera, pose, options.inlier_px);
      if (static_cast<int>(in.world.size()) < options.min_matches) return false;
    }
    kept = std::move(in);
  }
  *camera_from_world = pose;
  if (inliers) *inliers = std::move(kept);
  return true;
}

}  // namespace btrf
