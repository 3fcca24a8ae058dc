#pragma once
// Several models in one relocalizer (a building of rooms, each learned on its own): each frame is relocalized in the
// model that explains it, or in none. A cheap first stage (each RGB-D model's forest on a few pixels with a short
// RANSAC, scored by the share of the frame its map explains at that pose) ranks the models; the full pipeline (with
// its verifier) runs on those whose first-stage score is close to the best; the verified pose with the highest share of the frame its map explains is given, in the set's map
// frame (each model placed by its map_from_model). Two models that both explain the frame at poses that disagree in
// the map frame (two copies of a room, or two rooms alike) give no pose unless a prior tells them apart.
#include <memory>
#include <string>
#include <vector>

#include "btrf/geometry/pose.h"
#include "btrf/pipeline/relocalizer.h"

namespace btrf {

struct ModelSetOptions {
  int screen_pixels = 300;      // the first stage's query pixels per model (RGB-D models; RGB-only ones skip it)
  int screen_hypotheses = 64;   // and its RANSAC hypotheses
  // Models whose first-stage score is at least this share of the best model's run the full pipeline (at most
  // max_full of them, the best first); when none of those gives a pose, every other model runs too.
  double screen_keep_ratio = 0.5;
  int max_full = 2;
  // Two verified poses that disagree in the map frame (more than disagree_m or disagree_deg apart), the second
  // explaining at least ambiguous_share of what the first does: no pose ("cannot tell").
  double ambiguous_share = 0.9;
  double disagree_m = 0.10;
  double disagree_deg = 5.0;
  void validate() const;  // throws btrf::Error naming the bad field
};

struct ModelEntry {
  std::string name;
  std::shared_ptr<const Relocalizer> relocalizer;
  Pose map_from_model = Pose::Identity();  // the model's world frame in the set's map frame
};

class ModelSet : public Relocalizer {
 public:
  // Throws btrf::Error with no model, a null relocalizer, two models of the same name, or models of both kinds.
  ModelSet(std::vector<ModelEntry> models, const ModelSetOptions& options = {});
  // prior (may be null) in the map frame; each model is asked with it in its own frame. The result's
  // world_from_camera and covariance are in the map frame, model and model_name say which model.
  using Relocalizer::relocalize;
  RelocalizationResult relocalize(const RgbdFrame& frame, const PosePrior* prior) const override;
  const CameraModel& camera() const override { return models_.front().relocalizer->camera(); }
  bool needsDepth() const override { return models_.front().relocalizer->needsDepth(); }
  // Every model's registration must agree for one frame to serve them all: the first model's (the tools register a
  // dataset's depth once).
  std::optional<DepthRegistration> depthRegistration() const override {
    return models_.front().relocalizer->depthRegistration();
  }
  ModelKind kind() const override { return models_.front().relocalizer->kind(); }
  size_t numTrees() const override { return models_.front().relocalizer->numTrees(); }
  std::shared_ptr<const Relocalizer> withOptions(const PipelineOptions& options) const override;
  std::string describe() const override;
  size_t size() const { return models_.size(); }
  const ModelEntry& model(size_t i) const { return models_.at(i); }
  const ModelSetOptions& options() const { return options_; }

 private:
  std::vector<ModelEntry> models_;
  std::vector<std::shared_ptr<const Relocalizer>> screens_;  // the first stage's pipeline per model (null: none)
  ModelSetOptions options_;
};

// A prior or a result moved between frames: target_from_source * pose, the world-side covariance rotated.
PosePrior transformPrior(const PosePrior& prior, const Pose& target_from_source);
void transformResult(const Pose& target_from_source, RelocalizationResult* r);

}  // namespace btrf
