#include "btrf/geometry/pose_uncertainty.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "btrf/error.h"

namespace btrf {
namespace {

// A = [I, -[c]x; 0, I] (the header's position representation).
Covariance6d positionJacobian(const Eigen::Vector3d& c, double sign) {
  Covariance6d a = Covariance6d::Identity();
  a.block<3, 3>(0, 3) << 0, c.z(), -c.y(), -c.z(), 0, c.x(), c.y(), -c.x(), 0;  // -[c]x
  a.block<3, 3>(0, 3) *= sign;
  return a;
}

Covariance6d symmetric(const Covariance6d& m) {
  return 0.5 * (m + m.transpose());
}

double degToRad(double deg) {
  return deg * M_PI / 180.0;
}

// x^T m^-1 x for a symmetric positive definite m; infinity when it is not.
template <int N>
double mahalanobis2(const Eigen::Matrix<double, N, N>& m, const Eigen::Matrix<double, N, 1>& x) {
  const Eigen::LDLT<Eigen::Matrix<double, N, N>> ldlt(m);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || (ldlt.vectorD().array() <= 0.0).any())
    return std::numeric_limits<double>::infinity();
  const double d = x.dot(ldlt.solve(x));
  return std::isfinite(d) ? std::max(0.0, d) : std::numeric_limits<double>::infinity();
}

double medianOf(std::vector<double>* v) {
  const size_t mid = v->size() / 2;
  std::nth_element(v->begin(), v->begin() + mid, v->end());
  return (*v)[mid];
}

PoseNees neesInPositionForm(const Covariance6d& cov, const Vector6d& e) {
  PoseNees n;
  n.full = mahalanobis2<6>(cov, e);
  n.position = mahalanobis2<3>(cov.topLeftCorner<3, 3>(), e.head<3>());
  n.rotation = mahalanobis2<3>(cov.bottomRightCorner<3, 3>(), e.tail<3>());
  return n;
}

// The fit's samples in the position representation: A cov_gn A^T and the error vector.
struct Prepared {
  Covariance6d gn_position;
  Vector6d error;
  int inliers;
};

Covariance6d calibratedPositionForm(const Covariance6d& gn_position, int inliers, const PoseCalibration& c) {
  const double k = c.effective_inliers > 0.0 ? std::max(1.0, inliers / c.effective_inliers) : 1.0;
  Covariance6d cov = k * gn_position;
  const double ft2 = c.floor_translation_m * c.floor_translation_m;
  const double fr = degToRad(c.floor_rotation_deg);
  for (int i = 0; i < 3; ++i) {
    cov(i, i) += ft2;
    cov(i + 3, i + 3) += fr * fr;
  }
  return cov;
}

// How far the samples' NEES under c is from its chi-square distribution (0: medians and coverage exact).
double calibrationLoss(const std::vector<Prepared>& samples, const PoseCalibration& c, PoseCalibration* stats) {
  std::vector<double> full, position, rotation;
  int inside = 0;
  for (const Prepared& s : samples) {
    const PoseNees n = neesInPositionForm(calibratedPositionForm(s.gn_position, s.inliers, c), s.error);
    full.push_back(n.full);
    position.push_back(n.position);
    rotation.push_back(n.rotation);
    inside += n.inside95();
  }
  const double coverage = static_cast<double>(inside) / samples.size();
  const double m6 = medianOf(&full), mp = medianOf(&position), mr = medianOf(&rotation);
  if (stats) {
    stats->fitted_median_position_nees = mp;
    stats->fitted_inside_95_pct = 100.0 * coverage;
  }
  if (!std::isfinite(m6) || !std::isfinite(mp) || !std::isfinite(mr)) return std::numeric_limits<double>::infinity();
  const auto sq = [](double x) { return x * x; };
  // Being 5 points off the 95 % costs as much as a median 1.5x off its chi-square median.
  return sq(std::log(m6 / kChi2Median6)) + sq(std::log(mp / kChi2Median3)) + sq(std::log(mr / kChi2Median3)) +
         sq((coverage - 0.95) / 0.05 * std::log(1.5));
}

// 0 followed by `count` values from lo to hi, evenly spaced in log.
std::vector<double> zeroAndLogRange(double lo, double hi, int count) {
  std::vector<double> v{0.0};
  for (int i = 0; i < count; ++i) v.push_back(lo * std::pow(hi / lo, static_cast<double>(i) / (count - 1)));
  return v;
}

}  // namespace

Covariance6d covarianceForPosition(const Covariance6d& world_side, const Eigen::Vector3d& position) {
  const Covariance6d a = positionJacobian(position, 1.0);
  return symmetric(a * world_side * a.transpose());
}

Covariance6d worldSideFromPosition(const Covariance6d& position_side, const Eigen::Vector3d& position) {
  const Covariance6d a_inv = positionJacobian(position, -1.0);  // [I, -[c]x]^-1 = [I, [c]x]
  return symmetric(a_inv * position_side * a_inv.transpose());
}

PoseCalibration PoseCalibration::defaultFit() {
  PoseCalibration c;
  c.effective_inliers = 31.6;
  c.floor_translation_m = 0.0;
  c.floor_rotation_deg = 0.68;
  return c;
}

PoseCalibration PoseCalibration::defaultRgbFit() {
  PoseCalibration c;
  c.effective_inliers = 3.6;
  c.floor_translation_m = 0.0;
  c.floor_rotation_deg = 0.22;
  return c;
}

void PoseCalibration::validate() const {
  for (double v :
       {effective_inliers, floor_translation_m, floor_rotation_deg, fitted_median_position_nees, fitted_inside_95_pct,
        fitted_inlier_ratio_p5, fitted_inliers_p5})
    if (!std::isfinite(v) || v < 0.0)
      throw Error("pose calibration: negative or non-finite value " + std::to_string(v));
  if (fitted_poses < 0) throw Error("pose calibration: negative fitted_poses");
  if (fitted_inlier_ratio_p5 > 1.0) throw Error("pose calibration: fitted_inlier_ratio_p5 above 1");
}

Covariance6d calibratedCovariance(const Covariance6d& gauss_newton, int inliers, const Eigen::Vector3d& position,
                                  const PoseCalibration& calibration) {
  const Covariance6d in_position =
      calibratedPositionForm(covarianceForPosition(gauss_newton, position), inliers, calibration);
  return worldSideFromPosition(in_position, position);
}

Vector6d poseErrorVector(const Pose& estimate, const Eigen::Matrix4d& truth) {
  const Eigen::Matrix3d r_est = projectToSO3(estimate.linear());
  const Eigen::Matrix3d r_true = projectToSO3(truth.topLeftCorner<3, 3>());
  const Eigen::AngleAxisd aa(r_true * r_est.transpose());
  Vector6d e;
  e.head<3>() = truth.topRightCorner<3, 1>() - estimate.translation();
  e.tail<3>() = aa.angle() * aa.axis();
  return e;
}

PoseNees poseNees(const Pose& estimate, const Covariance6d& world_side, const Eigen::Matrix4d& truth) {
  return neesInPositionForm(covarianceForPosition(world_side, estimate.translation()),
                            poseErrorVector(estimate, truth));
}

double priorDistance2(const PosePrior& prior, const Pose& pose, const Covariance6d& pose_covariance) {
  return poseNees(prior.world_from_camera, prior.covariance + pose_covariance, pose.matrix()).full;
}

PoseCalibration fitPoseCalibration(const std::vector<CalibrationSample>& samples) {
  if (samples.size() < 5)
    throw Error("pose calibration: " + std::to_string(samples.size()) + " held-out poses, at least 5 needed");
  std::vector<Prepared> prepared;
  for (const CalibrationSample& s : samples)
    prepared.push_back({covarianceForPosition(s.gauss_newton, s.estimate.translation()),
                        poseErrorVector(s.estimate, s.truth), std::max(1, s.inliers)});
  // A coarse grid, then a finer one around its best. The translation floor stays 0: with it the fit trades the
  // floor against effective_inliers from one fold to the next (measured on redkitchen, docs/method.md); the
  // rotation floor is what the Gauss-Newton covariance lacks most.
  PoseCalibration best;
  double best_loss = calibrationLoss(prepared, best, nullptr);
  const auto search = [&](const std::vector<double>& ne, const std::vector<double>& ft, const std::vector<double>& fr) {
    for (double n : ne)
      for (double t : ft)
        for (double r : fr) {
          PoseCalibration c;
          c.effective_inliers = n;
          c.floor_translation_m = t;
          c.floor_rotation_deg = r;
          const double loss = calibrationLoss(prepared, c, nullptr);
          if (loss < best_loss) {
            best_loss = loss;
            best = c;
          }
        }
  };
  search(zeroAndLogRange(1.0, 1e5, 31), {0.0}, zeroAndLogRange(0.01, 10.0, 13));
  const auto around = [](double v, double step, double lo) {
    if (v <= 0.0) return std::vector<double>{0.0, lo};
    std::vector<double> out;
    for (int i = -3; i <= 3; ++i) out.push_back(v * std::pow(step, i / 3.0));
    return out;
  };
  const PoseCalibration coarse = best;
  search(around(coarse.effective_inliers, std::pow(1e5, 1.0 / 30), 1.0), {0.0},
         around(coarse.floor_rotation_deg, std::pow(1e3, 1.0 / 12), 0.01));
  best.fitted_poses = static_cast<int>(samples.size());
  calibrationLoss(prepared, best, &best);
  return best;
}

}  // namespace btrf
