#include "btrf/ransac/pnp_estimator.h"

#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "btrf/error.h"
#include "btrf/ransac/p3p.h"

namespace btrf {
namespace {

Pose fromRvecTvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  Eigen::Matrix3d rotation;
  Eigen::Vector3d t;
  cv::cv2eigen(r, rotation);
  cv::cv2eigen(tvec, t);
  Pose p = Pose::Identity();
  p.linear() = rotation;
  p.translation() = t;
  return p;
}

}  // namespace

void PnpEstimatorOptions::validate() const {
  if (!(reprojection_threshold_px > 0.0) || !std::isfinite(reprojection_threshold_px))
    throw Error("reprojection_threshold_px must be positive");
  if (!(min_sample_spread_px >= 0.0)) throw Error("min_sample_spread_px must be >= 0");
  if (refine_max_iterations < 1) throw Error("refine_max_iterations must be >= 1");
  if (max_refit_points < 0 || (max_refit_points > 0 && max_refit_points < 6))
    throw Error("max_refit_points must be 0 or >= 6");
}

PnpEstimator::PnpEstimator(const std::vector<Eigen::Vector2f>& pixels, const std::vector<Eigen::Vector3f>& world_points,
                           const std::vector<int>& first, const CameraModel& camera, const PnpEstimatorOptions& options)
    : pixels_(pixels), world_(world_points), first_(first), camera_(camera), options_(options) {
  options_.validate();
  camera_.validate();
  if (first.size() != pixels.size() + 1 || first.front() != 0 || first.back() != static_cast<int>(world_points.size()))
    throw Error("PnpEstimator: first must hold N + 1 offsets into world_points");
  owner_.resize(world_points.size());
  for (size_t i = 0; i < pixels.size(); ++i) {
    if (first[i + 1] < first[i]) throw Error("PnpEstimator: offsets must not decrease");
    for (int k = first[i]; k < first[i + 1]; ++k) owner_[k] = static_cast<int>(i);
  }
  threshold2_ = options_.reprojection_threshold_px * options_.reprojection_threshold_px;
}

double PnpEstimator::pointResidual2(const Model& model, size_t keypoint, size_t prediction) const {
  const Eigen::Vector3d p = model * world_[prediction].cast<double>();
  if (!(p.z() > 1e-6)) return std::numeric_limits<double>::infinity();
  return (camera_.project(p) - pixels_[keypoint].cast<double>()).squaredNorm();
}

double PnpEstimator::residual2(const Model& model, size_t i, int* which) const {
  double best = std::numeric_limits<double>::infinity();
  for (int k = first_[i]; k < first_[i + 1]; ++k) {
    const double d = pointResidual2(model, i, static_cast<size_t>(k));
    if (d < best) {
      best = d;
      if (which) *which = k;
    }
  }
  return best;
}

bool PnpEstimator::solveMinimal(const size_t* sample, Model* model) const {
  int key[4];
  for (int k = 0; k < 4; ++k) key[k] = owner_[sample[k]];
  const double spread2 = options_.min_sample_spread_px * options_.min_sample_spread_px;
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b)
      if (key[a] == key[b] || (pixels_[key[a]] - pixels_[key[b]]).cast<double>().squaredNorm() < spread2) return false;
  std::array<Eigen::Vector3d, 3> world;
  std::array<Eigen::Vector2d, 3> pixel;
  for (int k = 0; k < 3; ++k) {
    world[k] = world_[sample[k]].cast<double>();
    pixel[k] = pixels_[key[k]].cast<double>();
  }
  std::vector<Pose> solutions;
  if (solveP3P(world, pixel, camera_, &solutions) == 0) return false;
  double best = threshold2_;
  bool found = false;
  for (const Pose& s : solutions) {
    const double d = pointResidual2(s, key[3], sample[3]);
    if (d < best) {
      best = d;
      *model = s;
      found = true;
    }
  }
  return found;
}

bool PnpEstimator::refit(const std::vector<size_t>& inliers, Model* model) const {
  if (inliers.size() < 6) return false;
  std::vector<Eigen::Vector3d> world;
  std::vector<Eigen::Vector2d> pixel;
  const size_t cap = options_.max_refit_points > 0 ? static_cast<size_t>(options_.max_refit_points) : inliers.size();
  const double step = inliers.size() > cap ? static_cast<double>(inliers.size()) / cap : 1.0;
  world.reserve(std::min(cap, inliers.size()));
  pixel.reserve(std::min(cap, inliers.size()));
  for (double at = 0.0; at < static_cast<double>(inliers.size()); at += step) {
    const size_t i = inliers[static_cast<size_t>(at)];
    int which = -1;
    if (!std::isfinite(residual2(*model, i, &which)) || which < 0) continue;
    world.push_back(world_[which].cast<double>());
    pixel.push_back(pixels_[i].cast<double>());
  }
  return refinePnp(world, pixel, camera_, options_.refine_max_iterations, model);
}

bool refinePnp(const std::vector<Eigen::Vector3d>& world_points, const std::vector<Eigen::Vector2d>& pixels,
               const CameraModel& camera, int max_iterations, Pose* camera_from_world) {
  if (world_points.size() < 4 || world_points.size() != pixels.size()) return false;
  cv::Mat object(static_cast<int>(world_points.size()), 1, CV_64FC3);
  cv::Mat image(static_cast<int>(pixels.size()), 1, CV_64FC2);
  for (size_t k = 0; k < world_points.size(); ++k) {
    object.at<cv::Vec3d>(static_cast<int>(k)) = {world_points[k].x(), world_points[k].y(), world_points[k].z()};
    image.at<cv::Vec2d>(static_cast<int>(k)) = {pixels[k].x(), pixels[k].y()};
  }
  const cv::Matx33d k_matrix(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  cv::Mat r, rvec, tvec;
  Eigen::Matrix3d rotation = camera_from_world->linear();
  Eigen::Vector3d t = camera_from_world->translation();
  cv::eigen2cv(rotation, r);
  cv::Rodrigues(r, rvec);
  cv::eigen2cv(t, tvec);
  try {
    cv::solvePnPRefineLM(object, image, k_matrix, cv::noArray(), rvec, tvec,
                         cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, max_iterations, 1e-10));
  } catch (const cv::Exception&) {
    return false;
  }
  const Pose refined = fromRvecTvec(rvec, tvec);
  if (!refined.matrix().allFinite()) return false;
  *camera_from_world = refined;
  return true;
}

Eigen::Matrix<double, 6, 6> pnpPoseCovariance(const Pose& camera_from_world,
                                              const std::vector<Eigen::Vector3d>& world_points,
                                              const std::vector<Eigen::Vector2d>& pixels, const CameraModel& camera) {
  const Pose world_from_camera = camera_from_world.inverse();
  const size_t n = world_points.size();
  // Residuals of the pose Exp(delta) * world_from_camera, delta = (dt, dtheta) on the world side.
  auto residuals = [&](const Eigen::Matrix<double, 6, 1>& delta) {
    Pose d = Pose::Identity();
    const double angle = delta.tail<3>().norm();
    if (angle > 0) d.linear() = Eigen::AngleAxisd(angle, delta.tail<3>() / angle).toRotationMatrix();
    d.translation() = delta.head<3>();
    const Pose c_from_w = (d * world_from_camera).inverse();
    Eigen::VectorXd r(2 * n);
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d e = camera.project(c_from_w * world_points[i]) - pixels[i];
      r.segment<2>(2 * i) = e;
    }
    return r;
  };
  const Eigen::VectorXd r0 = residuals(Eigen::Matrix<double, 6, 1>::Zero());
  Eigen::MatrixXd j(2 * n, 6);
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Eigen::Matrix<double, 6, 1> step = Eigen::Matrix<double, 6, 1>::Zero();
    step[k] = h;
    j.col(k) = (residuals(step) - residuals(-step)) / (2 * h);
  }
  const double dof = std::max<double>(1.0, 2.0 * n - 6.0);
  const double sigma2 = r0.squaredNorm() / dof;
  const Eigen::Matrix<double, 6, 6> jtj = j.transpose() * j;
  Eigen::Matrix<double, 6, 6> cov = sigma2 * jtj.completeOrthogonalDecomposition().pseudoInverse();
  return 0.5 * (cov + cov.transpose());
}

}  // namespace btrf
