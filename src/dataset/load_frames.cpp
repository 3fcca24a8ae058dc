#include <exception>
#include <string>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"

namespace btrf {

std::vector<RgbdFrame> loadFramesWithPose(const Dataset& dataset) {
  std::vector<RgbdFrame> frames(dataset.frames.size());
  std::vector<std::string> errors(frames.size());
#pragma omp parallel for schedule(dynamic)
  for (long i = 0; i < static_cast<long>(frames.size()); ++i) {
    if (!dataset.frames[i].has_pose) continue;
    try {
      frames[i] = dataset.load(static_cast<size_t>(i));
    } catch (const std::exception& e) {
      errors[i] = e.what();
    }
  }
  for (const std::string& e : errors)
    if (!e.empty()) throw Error(e);
  std::vector<RgbdFrame> with_pose;
  for (RgbdFrame& f : frames)
    if (f.has_pose) with_pose.push_back(std::move(f));
  return with_pose;
}

}  // namespace btrf
