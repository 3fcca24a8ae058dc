#pragma once
// The relocalizer interface: a frame in, a camera pose with its quality out. Implemented by the RGB-D pipeline
// (RgbdRelocalizer: pixel-comparison forest, Kabsch in preemptive RANSAC) and the RGB-only pipeline
// (RgbRelocalizer: SIFT forest, P3P in preemptive RANSAC); openRelocalizer (model_loader.h) opens any model
// file and returns the right one.
#include <memory>
#include <optional>
#include <string>

#include "btrf/geometry/camera.h"
#include "btrf/geometry/depth_registration.h"
#include "btrf/geometry/frame.h"
#include "btrf/pipeline/options.h"
#include "btrf/pipeline/result.h"

namespace btrf {

enum class ModelKind { kRgbd, kRgb };
const char* toString(ModelKind kind);  // "RGB-D" | "RGB"

class Relocalizer {
 public:
  virtual ~Relocalizer() = default;
  // Never throws on bad data: an invalid frame (wrong types, mismatched sizes, no valid depth where depth is
  // needed, too few keypoints) is a failure with its reason.
  RelocalizationResult relocalize(const RgbdFrame& frame) const { return relocalize(frame, nullptr); }
  // With a prior (may be null; pose_uncertainty.h): RANSAC draws no hypothesis outside it (scenes with repeated
  // structure: ransac/within_prior.h), and a final pose outside it is a failure that says so.
  virtual RelocalizationResult relocalize(const RgbdFrame& frame, const PosePrior* prior) const = 0;
  // The camera the model was trained with (the query camera may differ: RgbdRelocalizer scales its offsets).
  virtual const CameraModel& camera() const = 0;
  virtual bool needsDepth() const = 0;
  // How the training frames' depth was registered to camera() (Forest::depthRegistration): a query's depth must
  // be registered the same way (the tools do it for a dataset). nullopt: depth used as registered.
  virtual std::optional<DepthRegistration> depthRegistration() const { return std::nullopt; }
  virtual ModelKind kind() const = 0;
  virtual size_t numTrees() const = 0;
  // The same model (shared, not copied) run with other options; throws btrf::Error when they are invalid.
  virtual std::shared_ptr<const Relocalizer> withOptions(const PipelineOptions& options) const = 0;
  // One line for logs: kind, trees, descriptor, training camera.
  virtual std::string describe() const = 0;
};

}  // namespace btrf
