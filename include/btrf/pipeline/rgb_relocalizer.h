#pragma once
// The RGB-only pipeline: a colour image with its intrinsics in, a camera pose with its quality out. SIFT
// keypoints -> forest with backtracking -> descriptor distance filter -> P3P in preemptive RANSAC ->
// Levenberg-Marquardt refinement on the inliers.
#include <memory>
#include <string>

#include "btrf/pipeline/relocalizer.h"
#include "btrf/pipeline/rgb_options.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

class RgbRelocalizer : public Relocalizer {
 public:
  RgbRelocalizer(std::shared_ptr<const RgbForest> forest, const RgbRelocalizerOptions& options);
  // Uses frame.color and frame.camera only (any depth is ignored).
  RelocalizationResult relocalize(const RgbdFrame& frame) const override;
  const CameraModel& camera() const override { return forest_->camera(); }
  bool needsDepth() const override { return false; }
  ModelKind kind() const override { return ModelKind::kRgb; }
  size_t numTrees() const override { return forest_->numTrees(); }
  std::shared_ptr<const Relocalizer> withOptions(const PipelineOptions& options) const override;
  std::string describe() const override;
  const RgbRelocalizerOptions& options() const { return options_; }
  const RgbForest& forest() const { return *forest_; }

 private:
  std::shared_ptr<const RgbForest> forest_;
  RgbRelocalizerOptions options_;
};

}  // namespace btrf
