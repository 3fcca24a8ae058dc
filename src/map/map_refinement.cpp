#include "btrf/map/map_refinement.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <future>
#include <limits>
#include <string>
#include <vector>

#include <omp.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <nanoflann.hpp>

#include "btrf/error.h"

namespace btrf {

void MapRefinementOptions::validate() const {
  if (enabled != 0 && enabled != 1) throw Error("map_refinement must be 0 or 1");
  if (!(prior_weight >= 0.0) || !std::isfinite(prior_weight)) throw Error("map_refinement_prior_weight must be >= 0");
  if (!(max_residual_m >= 0.0) || !std::isfinite(max_residual_m))
    throw Error("map_refinement_max_residual_m must be >= 0");
  if (!(covariance_scale > 0.0) || !std::isfinite(covariance_scale))
    throw Error("map_refinement_covariance_scale must be > 0");
  if (pixel_stride < 1) throw Error("map_refinement_pixel_stride must be >= 1");
  if (!(max_distance_m > 0.0) || !std::isfinite(max_distance_m)) throw Error("map refinement max distance must be > 0");
  if (!(sigma_m > 0.0) || !std::isfinite(sigma_m)) throw Error("map refinement sigma must be > 0");
  if (iterations < 1) throw Error("map_refinement_iterations must be >= 1");
  if (min_points < 6) throw Error("map refinement min points must be >= 6");
  if (!(max_shift_m > 0.0) || !(max_turn_deg > 0.0)) throw Error("map refinement max shift and turn must be > 0");
  if (!(correspondence_sigma_m >= 0.0) || !std::isfinite(correspondence_sigma_m))
    throw Error("map_refinement_correspondence_sigma_m must be >= 0");
}

void PoseVerifierOptions::validate() const {
  if (enabled != 0 && enabled != 1) throw Error("verifier must be 0 or 1");
  if (pixel_stride < 1) throw Error("verifier_pixel_stride must be >= 1");
  if (!(inlier_m > 0.0) || !std::isfinite(inlier_m)) throw Error("verifier_inlier_m must be > 0");
  if (!(min_normal_cos >= 0.0 && min_normal_cos <= 1.0)) throw Error("verifier_min_normal_cos must be in [0, 1]");
  if (!(min_share >= 0.0 && min_share <= 1.0)) throw Error("verifier_min_share must be in [0, 1]");
  if (!(weak_share >= 0.0 && weak_share <= 1.01)) throw Error("verifier_weak_share must be in [0, 1.01]");
  if (!(weak_inlier_ratio >= 0.0 && weak_inlier_ratio <= 1.0))
    throw Error("verifier_weak_inlier_ratio must be in [0, 1]");
  if (!(disagree_m > 0.0) || !std::isfinite(disagree_m) || !(disagree_deg > 0.0) || !std::isfinite(disagree_deg))
    throw Error("verifier_disagree_m and verifier_disagree_deg must be > 0");
  if (!(disagree_share >= 0.0 && disagree_share <= 1.0)) throw Error("verifier_disagree_share must be in [0, 1]");
  if (!(refine_margin >= -1.0 && refine_margin <= 1.0)) throw Error("verifier_refine_margin must be in [-1, 1]");
  if (!(refine_above_fine_share >= 0.0 && refine_above_fine_share <= 1.01))
    throw Error("verifier_refine_above_fine_share must be in [0, 1.01]");
  if (!(fine_m > 0.0 && fine_m <= inlier_m)) throw Error("verifier_fine_m must be in (0, verifier_inlier_m]");
  if (!(keypoints_below_share >= 0.0 && keypoints_below_share <= 1.01))
    throw Error("verifier_keypoints_below_share must be in [0, 1.01]");
  if (!(sift_below_share >= 0.0 && sift_below_share <= 1.01))
    throw Error("verifier_sift_below_share must be in [0, 1.01]");
  if (!(covariance_share >= 0.0 && covariance_share <= 1.0)) throw Error("verifier_covariance_share must be in [0, 1]");
}

namespace {

// The points as nanoflann's dataset adaptor wants them.
struct MapPoints {
  std::vector<Eigen::Vector3f> points;
  size_t kdtree_get_point_count() const { return points.size(); }
  float kdtree_get_pt(size_t i, size_t d) const { return points[i][static_cast<Eigen::Index>(d)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

// nanoflann (Debian libnanoflann-dev): exact nearest neighbours, about 7x faster than PCL's FLANN kd-tree on the
// redkitchen map (48 000 searches: 20 against 146 ms on one core); searches on a built index are const and run
// concurrently.
using MapTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, MapPoints>, MapPoints, 3>;
// nanoflann 1.5 (Debian 13) renamed SearchParams to SearchParameters; Debian 12 has 1.4.2.
#if NANOFLANN_VERSION >= 0x150
const nanoflann::SearchParameters kSearchParameters;
#else
const nanoflann::SearchParams kSearchParameters;
#endif

Eigen::Matrix3d skewOf(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// The camera point of pixel (u, v) and its surface normal from the points `step` pixels right and down; false
// without depth there or across a depth edge (neighbours more than 5 % nearer or farther).
bool pointWithNormal(const cv::Mat& depth, const CameraModel& camera, int u, int v, int step, Eigen::Vector3d* p,
                     Eigen::Vector3d* n) {
  if (u + step >= depth.cols || v + step >= depth.rows) return false;
  const float z = depth.at<float>(v, u), zu = depth.at<float>(v, u + step), zv = depth.at<float>(v + step, u);
  const auto ok = [z](float d) { return std::isfinite(d) && d > 0.0f && std::abs(d - z) < 0.05f * z; };
  if (!(std::isfinite(z) && z > 0.0f) || !ok(zu) || !ok(zv)) return false;
  *p = camera.unproject(u, v, z);
  const Eigen::Vector3d c = (camera.unproject(u + step, v, zu) - *p).cross(camera.unproject(u, v + step, zv) - *p);
  const double len = c.norm();
  if (!(len > 0.0)) return false;
  *n = c / len;
  return true;
}

}  // namespace

struct MapRefiner::Impl {
  MapPoints cloud;
  std::vector<Eigen::Vector3d> normals;  // unit, one per point (points without a normal are dropped)
  std::unique_ptr<MapTree> tree;         // set by the build
  // The kd-tree is built in a thread of its own (0.15-0.25 s for the demo's 1.1 million points): a model loads
  // without waiting for it, and the first refine() waits for it instead.
  std::shared_future<void> built;
  ~Impl() {
    if (built.valid()) built.wait();
  }
  // The map point nearest w within sqrt(max_d2) (false: none); the kd-tree must be built.
  bool nearest(const Eigen::Vector3d& w, float max_d2, size_t* index) const {
    const float q[3] = {static_cast<float>(w.x()), static_cast<float>(w.y()), static_cast<float>(w.z())};
    float d2 = 0.0f;
    nanoflann::KNNResultSet<float> found(1);
    found.init(index, &d2);
    tree->findNeighbors(found, q, kSearchParameters);
    return found.size() >= 1 && d2 <= max_d2;
  }
};

MapRefiner::MapRefiner(const MapCloud& cloud, double normal_radius_m)
    : MapRefiner(cloud, MapNormals(), normal_radius_m) {}

MapRefiner::MapRefiner(const MapCloud& cloud, const MapNormals& given, double normal_radius_m)
    : impl_(std::make_unique<Impl>()) {
  size_t finite = 0;
  for (const auto& p : cloud.points) finite += std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
  if (finite < 100) throw Error("the map has " + std::to_string(finite) + " points; refining needs 100");
  const MapNormals computed = given.size() == cloud.size() ? MapNormals() : computeMapNormals(cloud, normal_radius_m);
  const MapNormals& normals = given.size() == cloud.size() ? given : computed;
  impl_->cloud.points.reserve(finite);
  impl_->normals.reserve(finite);
  for (size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    const Eigen::Vector3d n(normals[i].normal_x, normals[i].normal_y, normals[i].normal_z);
    if (!n.allFinite() || n.norm() < 0.5) continue;
    impl_->cloud.points.push_back(p.getVector3fMap());
    impl_->normals.push_back(n.normalized());
  }
  if (impl_->cloud.points.size() < 100)
    throw Error("the map has " + std::to_string(impl_->cloud.points.size()) +
                " points with a surface normal; refining needs 100");
  // nanoflann 1.4's constructor builds the index.
  Impl* impl = impl_.get();
  impl->built = std::async(std::launch::async, [impl] {
                  impl->tree =
                      std::make_unique<MapTree>(3, impl->cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10));
                }).share();
}

MapRefiner::~MapRefiner() = default;

size_t MapRefiner::size() const {
  return impl_->cloud.points.size();
}

MapRefinementOutcome MapRefiner::refine(const cv::Mat& depth_m, const CameraModel& camera,
                                        const Covariance6d& prior_covariance, const MapRefinementOptions& o,
                                        Pose* world_from_camera, int threads, const PointPairs* pairs) const {
  o.validate();
  if (depth_m.empty() || depth_m.type() != CV_32FC1) throw Error("map refinement: the depth must be CV_32FC1 metres");
  MapRefinementOutcome out;
  std::vector<Eigen::Vector3d> camera_points;
  for (int v = 0; v < depth_m.rows; v += o.pixel_stride)
    for (int u = 0; u < depth_m.cols; u += o.pixel_stride) {
      const float z = depth_m.at<float>(v, u);
      if (std::isfinite(z) && z > 0.0f) camera_points.push_back(camera.unproject(u, v, z));
    }
  if (static_cast<int>(camera_points.size()) < o.min_points) return out;
  Covariance6d information = Covariance6d::Zero();
  if (o.prior_weight > 0.0) {
    if (!prior_covariance.allFinite()) return out;
    const Eigen::LDLT<Covariance6d> ldlt(prior_covariance);
    // LDLT "succeeds" on a semidefinite matrix and its solve zeroes the null directions: a prior without
    // information there would let the pose slide freely. Such a covariance is no prior: the pose stays.
    const Eigen::Matrix<double, 6, 1> d = ldlt.vectorD();
    if (ldlt.info() != Eigen::Success || !(d.minCoeff() > 1e-12 * d.cwiseAbs().maxCoeff())) return out;
    information = o.prior_weight * ldlt.solve(Covariance6d::Identity());
    if (!information.allFinite()) return out;
  }
  impl_->built.get();  // the kd-tree (waits while it is being built)
  const Pose start = *world_from_camera;
  Pose pose = start;
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  Vector6d offset = Vector6d::Zero();  // world side, from the start: x -> x + dt + dtheta x x
  const double inv_var = 1.0 / (o.sigma_m * o.sigma_m);
  const float max_d2 = static_cast<float>(o.max_distance_m * o.max_distance_m);
  const int team = std::max(1, threads > 0 ? threads : omp_get_max_threads());
  Covariance6d last_h = Covariance6d::Identity();
  for (int it = 0; it < o.iterations; ++it) {
    Covariance6d h = information;
    Vector6d g = information * offset;
    int used = 0;
    double r2 = 0.0;
    const int n = static_cast<int>(camera_points.size());
    // Per-thread sums added in thread order after the loop: the same frame gives the same pose (for a thread
    // count).
    std::vector<Covariance6d> h_parts(static_cast<size_t>(team), Covariance6d::Zero());
    std::vector<Vector6d> g_parts(static_cast<size_t>(team), Vector6d::Zero());
    std::vector<int> used_parts(static_cast<size_t>(team), 0);
    std::vector<double> r2_parts(static_cast<size_t>(team), 0.0);
#pragma omp parallel num_threads(team)
    {
      Covariance6d h_local = Covariance6d::Zero();
      Vector6d g_local = Vector6d::Zero();
      int used_local = 0;
      double r2_local = 0.0;
#pragma omp for schedule(static)
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector3d w = pose * camera_points[i];
        size_t nearest = 0;
        if (!impl_->nearest(w, max_d2, &nearest)) continue;
        const Eigen::Vector3d m = impl_->cloud.points[nearest].cast<double>();
        const Eigen::Vector3d& nrm = impl_->normals[nearest];
        const double residual = nrm.dot(w - m);
        const double huber = std::abs(residual) <= o.sigma_m ? 1.0 : o.sigma_m / std::abs(residual);
        Vector6d j;
        j << nrm, w.cross(nrm);
        h_local.noalias() += (huber * inv_var) * j * j.transpose();
        g_local.noalias() += (huber * inv_var * residual) * j;
        ++used_local;
        r2_local += residual * residual;
      }
      const size_t slot = static_cast<size_t>(omp_get_thread_num());
      h_parts[slot] = h_local;
      g_parts[slot] = g_local;
      used_parts[slot] = used_local;
      r2_parts[slot] = r2_local;
    }
    for (int t = 0; t < team; ++t) {
      h += h_parts[static_cast<size_t>(t)];
      g += g_parts[static_cast<size_t>(t)];
      used += used_parts[static_cast<size_t>(t)];
      r2 += r2_parts[static_cast<size_t>(t)];
    }
    if (pairs && o.correspondence_sigma_m > 0.0) {  // 3-D residuals w - m, d(w + dt + dtheta x w) = [I, -[w]x]
      const double sigma = o.correspondence_sigma_m, inv = 1.0 / (sigma * sigma);
      const size_t m = std::min(pairs->camera.size(), pairs->world.size());
      for (size_t i = 0; i < m; ++i) {
        const Eigen::Vector3d w = pose * pairs->camera[i].cast<double>();
        const Eigen::Vector3d r = w - pairs->world[i].cast<double>();
        const double norm = r.norm();
        const double huber = norm <= sigma ? 1.0 : sigma / norm;
        Eigen::Matrix<double, 3, 6> j;
        j << Eigen::Matrix3d::Identity(), -skewOf(w);
        h.noalias() += (huber * inv) * j.transpose() * j;
        g.noalias() += (huber * inv) * j.transpose() * r;
      }
    }
    if (used > 0) out.residual_rms_m = std::sqrt(r2 / used);
    out.points = used;
    if (used < o.min_points) return out;  // not applied; the points and their residual reported
    last_h = h;
    const Vector6d step = -h.ldlt().solve(g);
    if (!step.allFinite()) return out;
    Pose delta = Pose::Identity();
    const double angle = step.tail<3>().norm();
    if (angle > 0.0) delta.linear() = Eigen::AngleAxisd(angle, step.tail<3>() / angle).toRotationMatrix();
    delta.translation() = step.head<3>();
    pose = delta * pose;
    offset += step;
    if (step.norm() < 1e-5) break;  // 0.01 mm, 0.01 mrad
  }
  out.shift_m = (pose.translation() - start.translation()).norm();
  out.turn_deg = Eigen::AngleAxisd(Eigen::Matrix3d(pose.linear() * start.linear().transpose())).angle() * 180.0 / M_PI;
  if (out.shift_m > o.max_shift_m || out.turn_deg > o.max_turn_deg) return out;
  if (o.max_residual_m > 0.0 && out.residual_rms_m > o.max_residual_m) return out;
  out.covariance = last_h.ldlt().solve(Covariance6d::Identity());
  if (!out.covariance.allFinite()) return out;
  out.applied = true;
  *world_from_camera = pose;
  return out;
}

// Pixels between a point and the neighbours its normal comes from: Kinect depth is quantized to about 1 cm at 3 m,
// so neighbours 2 pixels apart (1 cm) give a noisy normal; 6 pixels apart about 3 cm.
constexpr int kNormalStep = 6;

MapAgreement MapRefiner::agreement(const cv::Mat& depth_m, const CameraModel& camera, const Pose& world_from_camera,
                                   const PoseVerifierOptions& o, int threads) const {
  o.validate();
  if (depth_m.empty() || depth_m.type() != CV_32FC1) throw Error("map agreement: the depth must be CV_32FC1 metres");
  impl_->built.get();
  const int team = std::max(1, threads > 0 ? threads : omp_get_max_threads());
  const float max_d2 = static_cast<float>(4.0 * o.inlier_m * o.inlier_m);  // the nearest map point within 2 x inlier_m
  const Eigen::Matrix3d rotation = world_from_camera.linear();
  int valid = 0, explained = 0, fine = 0;
  const int rows = (depth_m.rows + o.pixel_stride - 1) / o.pixel_stride;
#pragma omp parallel for num_threads(team) schedule(static) reduction(+ : valid, explained, fine)
  for (int row = 0; row < rows; ++row) {
    const int v = row * o.pixel_stride;
    for (int u = 0; u < depth_m.cols; u += o.pixel_stride) {
      Eigen::Vector3d p, n = Eigen::Vector3d::Zero();
      if (o.min_normal_cos > 0.0) {
        if (!pointWithNormal(depth_m, camera, u, v, kNormalStep, &p, &n)) continue;
      } else {
        const float z = depth_m.at<float>(v, u);
        if (!(std::isfinite(z) && z > 0.0f)) continue;
        p = camera.unproject(u, v, z);
      }
      ++valid;
      const Eigen::Vector3d w = world_from_camera * p;
      size_t nearest = 0;
      if (!impl_->nearest(w, max_d2, &nearest)) continue;
      const Eigen::Vector3d& nrm = impl_->normals[nearest];
      const double distance = std::abs(nrm.dot(w - impl_->cloud.points[nearest].cast<double>()));
      if (distance > o.inlier_m) continue;
      if (o.min_normal_cos > 0.0 && std::abs(nrm.dot(rotation * n)) < o.min_normal_cos) continue;
      ++explained;
      fine += distance <= o.fine_m;
    }
  }
  MapAgreement a;
  a.valid = valid;
  a.explained = explained;
  a.explained_fine = fine;
  // The map rendered from the pose: at most about 200 000 of its points, the nearest per cell.
  const int s = o.render_stride, cols = (depth_m.cols + s - 1) / s, cells_rows = (depth_m.rows + s - 1) / s;
  std::vector<float> zbuffer(static_cast<size_t>(cols) * cells_rows, std::numeric_limits<float>::infinity());
  const Eigen::Matrix3f rt = rotation.transpose().cast<float>();
  const Eigen::Vector3f t = world_from_camera.translation().cast<float>();
  const size_t n = impl_->cloud.points.size(), step = std::max<size_t>(1, n / 200000);
  const float fx = static_cast<float>(camera.fx / s), fy = static_cast<float>(camera.fy / s),
              cx = static_cast<float>(camera.cx / s), cy = static_cast<float>(camera.cy / s);
  for (size_t i = 0; i < n; i += step) {
    const Eigen::Vector3f c = rt * (impl_->cloud.points[i] - t);
    if (!(c.z() > 0.1f)) continue;
    const float u = fx * c.x() / c.z() + cx, v = fy * c.y() / c.z() + cy;
    if (!(u >= 0.0f && v >= 0.0f && u < cols && v < cells_rows)) continue;
    float& z = zbuffer[static_cast<size_t>(v) * cols + static_cast<size_t>(u)];
    z = std::min(z, c.z());
  }
  for (int cv = 0; cv < cells_rows; ++cv)
    for (int cu = 0; cu < cols; ++cu) {
      const float zm = zbuffer[static_cast<size_t>(cv) * cols + cu];
      if (!std::isfinite(zm)) continue;
      const int u = std::min(depth_m.cols - 1, cu * s + s / 2), v = std::min(depth_m.rows - 1, cv * s + s / 2);
      const float z = depth_m.at<float>(v, u);
      if (!(std::isfinite(z) && z > 0.0f)) continue;
      ++a.rendered;
      const float tol = std::max(0.05f, 0.03f * zm);
      if (std::abs(z - zm) <= tol)
        ++a.consistent;
      else if (z > zm + tol)
        ++a.behind;
    }
  return a;
}

std::shared_ptr<const MapRefiner> makeMapRefiner(const MapCloud& map, std::shared_ptr<const MapNormals>* normals,
                                                 std::string* why) {
  if (!*normals || (*normals)->size() != map.size())
    *normals = std::make_shared<const MapNormals>(computeMapNormals(map));
  try {
    return std::make_shared<const MapRefiner>(map, **normals);
  } catch (const Error& e) {
    if (why) *why = e.what();
    return nullptr;
  }
}

std::string mapNotRefinedWarning(const std::string& map_path, const std::string& why) {
  return "btrf: warning: " + map_path + ": not used for the map refinement (" + why + "); the poses are not refined";
}

MapBeside openMapBeside(const std::string& model_path) {
  MapBeside out;
  const std::string path = mapPathFor(model_path);
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return out;
  auto normals = std::make_shared<MapNormals>();
  try {
    out.cloud = std::make_shared<const MapCloud>(loadMapCloud(path, normals.get()));
  } catch (const std::exception& e) {
    throw Error(std::string(e.what()) + " (the map beside the model " + model_path +
                ", read for the map refinement: remove it to run without the refinement, or train again)");
  }
  out.normals = std::move(normals);
  std::string why;
  out.refiner = makeMapRefiner(*out.cloud, &out.normals, &why);
  if (!out.refiner) std::fprintf(stderr, "%s\n", mapNotRefinedWarning(path, why).c_str());
  return out;
}

std::shared_ptr<const MapRefiner> openMapRefiner(const std::string& model_path) {
  return openMapBeside(model_path).refiner;
}

}  // namespace btrf
