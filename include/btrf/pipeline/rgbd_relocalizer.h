#pragma once
// The RGB-D pipeline: sampled pixels with depth -> WHT descriptors -> forest with backtracking -> Kabsch in
// preemptive RANSAC -> refinement on the inliers (Meng et al. 2017, section III).
#include <memory>
#include <string>

#include <Eigen/Core>

#include "btrf/forest/forest.h"
#include "btrf/pipeline/relocalizer.h"
#include "btrf/pipeline/rgbd_options.h"

namespace btrf {

class RgbdRelocalizer : public Relocalizer {
 public:
  RgbdRelocalizer(std::shared_ptr<const Forest> forest, const RgbdRelocalizerOptions& options);
  RelocalizationResult relocalize(const RgbdFrame& frame) const override;
  const CameraModel& camera() const override { return forest_->camera(); }
  bool needsDepth() const override { return true; }
  ModelKind kind() const override { return ModelKind::kRgbd; }
  size_t numTrees() const override { return forest_->numTrees(); }
  std::shared_ptr<const Relocalizer> withOptions(const PipelineOptions& options) const override;
  std::string describe() const override;
  const RgbdRelocalizerOptions& options() const { return options_; }
  const Forest& forest() const { return *forest_; }

 private:
  std::shared_ptr<const Forest> forest_;
  RgbdRelocalizerOptions options_;
};

// Covariance of a world_from_camera pose fitted to point pairs (see RelocalizationResult::covariance).
Eigen::Matrix<double, 6, 6> rigidPoseCovariance(const Pose& world_from_camera, const Eigen::Matrix3Xd& camera_points,
                                                const Eigen::Matrix3Xd& world_points);

}  // namespace btrf
