#include "btrf/learning/model_slot.h"

#include <chrono>
#include <sstream>

#include "btrf/pipeline/model_loader.h"

namespace btrf {

bool ModelSlot::load(const std::string& path, std::string* message) {
  std::lock_guard<std::mutex> changing(change_mutex_);
  const auto t0 = std::chrono::steady_clock::now();
  std::shared_ptr<const Relocalizer> next;
  try {
    next = openModels(splitModelList(path), options());  // "a.btrf,b.btrf": a set of models
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(mutex_);
    *message = "cannot load model '" + path + "': " + e.what() +
               (relocalizer_ ? "; still using " + path_ : std::string("; no model loaded"));
    return false;
  }
  std::ostringstream s;
  s << "loaded " << path << ": " << next->describe() << " ("
    << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s)";
  if (next->depthRegistration())
    s << "; the node does not register depth itself: subscribe depth to a topic registered to the colour camera "
         "(a driver's depth_registered)";
  *message = s.str();
  std::lock_guard<std::mutex> lock(mutex_);
  relocalizer_ = next;
  installed_.reset();
  path_ = path;
  status_ = std::string(toString(next->kind())) + " model " + path + " loaded";
  return true;
}

void ModelSlot::setOptions(const PipelineOptions& options) {
  std::lock_guard<std::mutex> changing(change_mutex_);
  options.validate();
  const std::shared_ptr<const Relocalizer> current = relocalizer();
  // A new relocalizer on the same model (shared, not copied); a frame being processed keeps the old one.
  const std::shared_ptr<const Relocalizer> next = current ? current->withOptions(options) : nullptr;
  std::lock_guard<std::mutex> lock(mutex_);
  options_ = options;
  relocalizer_ = next;
}

void ModelSlot::install(std::shared_ptr<const Model> model, const std::string& path, const std::string& status) {
  std::lock_guard<std::mutex> changing(change_mutex_);
  // A frame being processed keeps the relocalizer it started with (shared_ptr).
  // No model (live learning before the first forest is trained): no relocalizer, the status says why.
  const std::shared_ptr<const Relocalizer> next = model ? openRelocalizer(*model, options()) : nullptr;
  std::lock_guard<std::mutex> lock(mutex_);
  relocalizer_ = next;
  installed_ = std::move(model);
  path_ = path;
  status_ = status;
}

std::shared_ptr<const Model> ModelSlot::installed() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return installed_;
}

std::shared_ptr<const Relocalizer> ModelSlot::relocalizer() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return relocalizer_;
}

PipelineOptions ModelSlot::options() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return options_;
}

std::string ModelSlot::path() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return path_;
}

std::string ModelSlot::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return status_;
}

void ModelSlot::setStatus(const std::string& status) {
  std::lock_guard<std::mutex> lock(mutex_);
  status_ = status;
}

}  // namespace btrf
