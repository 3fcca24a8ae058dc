#include "btrf/rgb/label_triangulation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>

#include "btrf/error.h"
#include "btrf/geometry/pixel_grid.h"

namespace btrf {
namespace {

struct View {
  Eigen::Matrix3d r;  // camera_from_world
  Eigen::Vector3d t;
  Eigen::Vector3d centre;
  Eigen::Vector3d axis;  // optical axis in the world
};

// Neighbour frames of frame i: optical axes within the angle, centres within the baselines, spread evenly
// over the eligible baselines (nearest to farthest).
std::vector<int> chooseNeighbours(const std::vector<View>& views, size_t i, const LabelTriangulationOptions& o) {
  const double cos_max = std::cos(o.max_view_angle_deg * M_PI / 180.0);
  std::vector<std::pair<double, int>> eligible;
  for (size_t j = 0; j < views.size(); ++j) {
    if (j == i) continue;
    const double b = (views[j].centre - views[i].centre).norm();
    if (b < o.min_baseline_m || b > o.max_baseline_m) continue;
    if (views[j].axis.dot(views[i].axis) < cos_max) continue;
    eligible.emplace_back(b, static_cast<int>(j));
  }
  std::sort(eligible.begin(), eligible.end());
  std::vector<int> out;
  const size_t n = eligible.size(), m = static_cast<size_t>(o.neighbours);
  if (n <= m) {
    for (const auto& e : eligible) out.push_back(e.second);
    return out;
  }
  for (size_t k = 0; k < m; ++k) {
    const size_t at = m == 1 ? n / 2 : (k * (n - 1)) / (m - 1);
    out.push_back(eligible[at].second);
  }
  return out;
}

struct Ray {
  int view;
  Eigen::Vector2d pixel;
};

// Gauss-Newton on the point: reprojection residuals of every ray (sigma pixel_sigma) and the depth prior in
// the own view (rays[0]). Returns false when the system is degenerate.
bool fitPoint(const std::vector<View>& views, const std::vector<Ray>& rays, const CameraModel& cam, double depth,
              const LabelTriangulationOptions& o, Eigen::Vector3d* x) {
  const double w_px = 1.0 / (o.pixel_sigma * o.pixel_sigma);
  const double sd = o.depth_sigma_fraction * depth, w_d = 1.0 / (sd * sd);
  const View& own = views[rays[0].view];
  for (int it = 0; it < 6; ++it) {
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (const Ray& ray : rays) {
      const View& v = views[ray.view];
      const Eigen::Vector3d p = v.r * *x + v.t;
      if (p.z() < 1e-3) return false;
      const double iz = 1.0 / p.z();
      const Eigen::Vector2d e(cam.fx * p.x() * iz + cam.cx - ray.pixel.x(), cam.fy * p.y() * iz + cam.cy - ray.pixel.y());
      Eigen::Matrix<double, 2, 3> jp;
      jp << cam.fx * iz, 0.0, -cam.fx * p.x() * iz * iz, 0.0, cam.fy * iz, -cam.fy * p.y() * iz * iz;
      const Eigen::Matrix<double, 2, 3> j = jp * v.r;
      h += w_px * j.transpose() * j;
      g += w_px * j.transpose() * e;
    }
    const Eigen::Vector3d jz = own.r.row(2).transpose();
    const double ez = (own.r.row(2) * *x)(0) + own.t.z() - depth;
    h += w_d * jz * jz.transpose();
    g += w_d * jz * ez;
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(h);
    if (ldlt.info() != Eigen::Success) return false;
    const Eigen::Vector3d step = ldlt.solve(-g);
    if (!step.allFinite()) return false;
    *x += step;
    if (step.norm() < 1e-6) break;
  }
  return true;
}

double reprojectionError(const View& v, const CameraModel& cam, const Eigen::Vector3d& x, const Eigen::Vector2d& u) {
  const Eigen::Vector3d p = v.r * x + v.t;
  if (p.z() < 1e-3) return std::numeric_limits<double>::infinity();
  return std::hypot(cam.fx * p.x() / p.z() + cam.cx - u.x(), cam.fy * p.y() / p.z() + cam.cy - u.y());
}

}  // namespace

LabelTriangulationStats triangulateLabels(std::vector<RgbSampleSet>* frames,
                                          const std::vector<Eigen::Matrix4d>& world_from_camera,
                                          const CameraModel& camera, const LabelTriangulationOptions& o) {
  o.validate();
  if (frames->size() != world_from_camera.size())
    throw Error("triangulateLabels: " + std::to_string(frames->size()) + " frames but " +
                std::to_string(world_from_camera.size()) + " poses");
  LabelTriangulationStats stats;
  if (o.neighbours == 0 || frames->empty()) return stats;
  std::vector<View> views(frames->size());
  for (size_t k = 0; k < frames->size(); ++k) {
    const Eigen::Matrix3d r = world_from_camera[k].topLeftCorner<3, 3>();
    const Eigen::Vector3d t = world_from_camera[k].topRightCorner<3, 1>();
    views[k] = {r.transpose(), -r.transpose() * t, t, r.col(2)};
  }
  std::vector<PixelGrid> grids;
  grids.reserve(frames->size());
  for (const RgbSampleSet& f : *frames) grids.emplace_back(f.pixels, camera.width, camera.height, o.search_radius_px);

  std::vector<std::vector<Eigen::Vector3f>> refined(frames->size());
  std::vector<int64_t> refined_count(frames->size(), 0), ray_count(frames->size(), 0);
  std::vector<std::vector<float>> shifts(frames->size());
  const float max_d2 = o.max_descriptor_distance * o.max_descriptor_distance;
  const float ratio2 = o.ratio * o.ratio;
  const double max_dis2 = o.max_label_disagreement_m * o.max_label_disagreement_m;
#pragma omp parallel for schedule(dynamic, 1)
  for (long fi = 0; fi < static_cast<long>(frames->size()); ++fi) {
    const RgbSampleSet& f = (*frames)[fi];
    refined[fi] = f.world;
    if (f.pixels.size() != f.world.size() || f.world.empty()) continue;
    const std::vector<int> neighbours = chooseNeighbours(views, static_cast<size_t>(fi), o);
    std::vector<Ray> rays;
    for (size_t s = 0; s < f.world.size(); ++s) {
      const Eigen::Vector3d x0 = f.world[s].cast<double>();
      const float* d = f.root_sift.ptr<float>(static_cast<int>(s));
      rays.assign(1, Ray{static_cast<int>(fi), f.pixels[s].cast<double>()});
      for (int j : neighbours) {
        const RgbSampleSet& g = (*frames)[j];
        if (g.pixels.size() != g.world.size() || g.world.empty()) continue;
        const Eigen::Vector3d p = views[j].r * x0 + views[j].t;
        if (p.z() < 0.05) continue;
        const double u = camera.fx * p.x() / p.z() + camera.cx, v = camera.fy * p.y() / p.z() + camera.cy;
        if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) continue;
        float best = std::numeric_limits<float>::infinity(), second = best;
        int best_k = -1;
        grids[j].forEachWithin(u, v, o.search_radius_px, [&](int k) {
          const float* e = g.root_sift.ptr<float>(k);
          float dot = 0.f;
          for (int z = 0; z < kSiftSize; ++z) dot += d[z] * e[z];
          const float d2 = std::max(0.f, 2.f - 2.f * dot);
          if (d2 < best) {
            second = best;
            best = d2;
            best_k = k;
          } else if (d2 < second) {
            second = d2;
          }
        });
        if (best_k < 0 || best > max_d2 || best > ratio2 * second) continue;
        if ((g.world[best_k].cast<double>() - x0).squaredNorm() > max_dis2) continue;
        rays.push_back(Ray{j, g.pixels[best_k].cast<double>()});
      }
      if (rays.size() < 2) continue;
      const double depth = (views[fi].r * x0 + views[fi].t).z();
      Eigen::Vector3d x = x0;
      bool ok = fitPoint(views, rays, camera, depth, o, &x);
      // Drop the worst other ray while it is an outlier, refitting from the label.
      while (ok && rays.size() >= 2) {
        size_t worst = 0;
        double worst_e = 0.0;
        for (size_t q = 1; q < rays.size(); ++q) {
          const double e = reprojectionError(views[rays[q].view], camera, x, rays[q].pixel);
          if (e > worst_e) {
            worst_e = e;
            worst = q;
          }
        }
        if (worst_e <= o.outlier_px) break;
        rays.erase(rays.begin() + static_cast<long>(worst));
        if (rays.size() < 2) {
          ok = false;
          break;
        }
        x = x0;
        ok = fitPoint(views, rays, camera, depth, o, &x);
      }
      if (!ok || reprojectionError(views[fi], camera, x, rays[0].pixel) > o.outlier_px) continue;
      const double shift = (x - x0).norm();
      if (!(shift <= o.max_shift_m)) continue;
      refined[fi][s] = x.cast<float>();
      ++refined_count[fi];
      ray_count[fi] += static_cast<int64_t>(rays.size());
      shifts[fi].push_back(static_cast<float>(shift));
    }
  }
  std::vector<float> all_shifts;
  for (size_t k = 0; k < frames->size(); ++k) {
    stats.samples += static_cast<int64_t>((*frames)[k].world.size());
    stats.refined += refined_count[k];
    stats.observations += ray_count[k];
    all_shifts.insert(all_shifts.end(), shifts[k].begin(), shifts[k].end());
    (*frames)[k].world.swap(refined[k]);
  }
  if (!all_shifts.empty()) {
    std::nth_element(all_shifts.begin(), all_shifts.begin() + all_shifts.size() / 2, all_shifts.end());
    stats.median_shift_m = all_shifts[all_shifts.size() / 2];
  }
  return stats;
}

}  // namespace btrf
