#pragma once
// What the forest pipelines share: the forest they run (shared between relocalizers with other options, never
// copied), their options, and the Relocalizer members that follow from those. Derived supplies kKind and
// ownOptions (its part of PipelineOptions).
#include <memory>
#include <string>

#include "btrf/error.h"
#include "btrf/pipeline/relocalizer.h"

namespace btrf {

template <typename Derived, typename ForestT, typename OptionsT>
class ForestRelocalizer : public Relocalizer {
 public:
  const CameraModel& camera() const override { return forest_->camera(); }
  ModelKind kind() const override { return Derived::kKind; }
  size_t numTrees() const override { return forest_->numTrees(); }
  std::shared_ptr<const Relocalizer> withOptions(const PipelineOptions& options) const override {
    return std::make_shared<const Derived>(forest_, Derived::ownOptions(options));
  }
  const OptionsT& options() const { return options_; }
  const ForestT& forest() const { return *forest_; }

 protected:
  // Throws btrf::Error without a trained forest or with invalid options.
  ForestRelocalizer(std::shared_ptr<const ForestT> forest, const OptionsT& options)
      : forest_(std::move(forest)), options_(options) {
    if (!forest_ || forest_->numTrees() == 0)
      throw Error(std::string("the ") + toString(Derived::kKind) + " relocalizer needs a trained forest");
    options_.validate();
  }

  std::shared_ptr<const ForestT> forest_;
  OptionsT options_;
};

}  // namespace btrf
