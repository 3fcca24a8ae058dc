#pragma once
// A RANSAC estimator restricted to a pose prior (ROS: initialpose): a minimal sample whose solution lies outside
// the prior counts as degenerate, so RANSAC draws another and no hypothesis outside it is scored. Without a prior
// (null) it is the estimator itself.
//   const WithinPrior<KabschEstimator> estimator(prior, camera_points, world_points, per_pixel, options);
// The estimator says how its model maps to world_from_camera: static Pose worldFromCamera(const Model&).
#include <cstddef>
#include <utility>

#include "btrf/geometry/pose_uncertainty.h"

namespace btrf {

template <class Estimator>
class WithinPrior : public Estimator {
 public:
  using Model = typename Estimator::Model;

  template <class... Args>
  explicit WithinPrior(const PosePrior* prior, Args&&... args)
      : Estimator(std::forward<Args>(args)...), prior_(prior) {}

  bool solveMinimal(const size_t* sample, Model* model) const {
    if (!Estimator::solveMinimal(sample, model)) return false;
    return !prior_ ||
           priorDistance2(*prior_, Estimator::worldFromCamera(*model), Covariance6d::Zero()) <= prior_->gate;
  }

 private:
  const PosePrior* prior_;
};

}  // namespace btrf
