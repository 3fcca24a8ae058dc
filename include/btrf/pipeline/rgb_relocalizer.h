#pragma once
// The RGB-only pipeline: a colour image with its intrinsics in, a camera pose with its quality out. SIFT
// keypoints -> forest with backtracking -> descriptor distance filter -> P3P in preemptive RANSAC ->
// Levenberg-Marquardt refinement on the inliers.
#include <memory>
#include <string>

#include "btrf/pipeline/forest_relocalizer.h"
#include "btrf/pipeline/rgb_options.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

class RgbRelocalizer : public ForestRelocalizer<RgbRelocalizer, RgbForest, RgbRelocalizerOptions> {
 public:
  static constexpr ModelKind kKind = ModelKind::kRgb;
  static const RgbRelocalizerOptions& ownOptions(const PipelineOptions& o) { return o.rgb; }
  RgbRelocalizer(std::shared_ptr<const RgbForest> forest, const RgbRelocalizerOptions& options)
      : ForestRelocalizer(std::move(forest), options) {}
  // Uses frame.color and frame.camera only (any depth is ignored).
  using Relocalizer::relocalize;
  RelocalizationResult relocalize(const RgbdFrame& frame, const PosePrior* prior) const override;
  bool needsDepth() const override { return false; }
  std::string describe() const override;
};

}  // namespace btrf
