#pragma once
// The node's model: the relocalizer of the loaded model file (any kind, btrf::openModels) or of the model learnt
// live (learning/live_learner.h), with the options in use. ~load_model swaps in another model, dynamic_reconfigure
// other options over the same model, live learning the model it refilled or retrained; one change at a time, and
// a frame being processed finishes with what it started with.
#include <memory>
#include <mutex>
#include <string>

#include "btrf/pipeline/model.h"
#include "btrf/pipeline/relocalizer.h"

namespace btrf {

class ModelSlot {
 public:
  explicit ModelSlot(const PipelineOptions& options) : options_(options) {}

  // Opens path with the options in use. False, with the reason in *message, when it cannot (the model in use,
  // if any, stays); true with a line that describes the model.
  bool load(const std::string& path, std::string* message);
  // Validates the options and swaps in a relocalizer with them over the same model (throws btrf::Error; the
  // options in use are then unchanged).
  void setOptions(const PipelineOptions& options);
  // Swaps in the relocalizer of `model` (live learning: openRelocalizer(Model)) with the options in use; `path`
  // names it. A null model leaves no relocalizer (status says why).
  void install(std::shared_ptr<const Model> model, const std::string& path, const std::string& status);
  // The model installed last (null: none, or a model file loaded by load()).
  std::shared_ptr<const Model> installed() const;

  std::shared_ptr<const Relocalizer> relocalizer() const;  // null: none loaded
  PipelineOptions options() const;
  std::string path() const;
  std::string status() const;  // why there is no model, or what is loaded
  void setStatus(const std::string& status);

 private:
  std::mutex change_mutex_;  // ~load_model and dynamic_reconfigure, one at a time
  mutable std::mutex mutex_;
  PipelineOptions options_;
  std::shared_ptr<const Relocalizer> relocalizer_;
  std::shared_ptr<const Model> installed_;
  std::string path_, status_;
};

}  // namespace btrf
