#pragma once
// The RGB-D pipeline: sampled pixels with depth -> WHT descriptors -> forest with backtracking -> Kabsch in
// preemptive RANSAC -> refinement on the inliers (Meng et al. 2017, section III).
#include <memory>
#include <string>

#include <Eigen/Core>

#include "btrf/forest/forest.h"
#include "btrf/pipeline/forest_relocalizer.h"
#include "btrf/pipeline/rgbd_options.h"

namespace btrf {

class RgbdRelocalizer : public ForestRelocalizer<RgbdRelocalizer, Forest, RgbdRelocalizerOptions> {
 public:
  static constexpr ModelKind kKind = ModelKind::kRgbd;
  static const RgbdRelocalizerOptions& ownOptions(const PipelineOptions& o) { return o.rgbd; }
  RgbdRelocalizer(std::shared_ptr<const Forest> forest, const RgbdRelocalizerOptions& options)
      : ForestRelocalizer(std::move(forest), options) {}
  using Relocalizer::relocalize;
  RelocalizationResult relocalize(const RgbdFrame& frame, const PosePrior* prior) const override;
  bool needsDepth() const override { return true; }
  std::string describe() const override;
};

// Covariance of a world_from_camera pose fitted to point pairs (see RelocalizationResult::covariance).
Eigen::Matrix<double, 6, 6> rigidPoseCovariance(const Pose& world_from_camera, const Eigen::Matrix3Xd& camera_points,
                                                const Eigen::Matrix3Xd& world_points);

}  // namespace btrf
