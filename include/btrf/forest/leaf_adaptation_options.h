#pragma once
// The options of online leaf adaptation (forest/leaf_adaptation.h), alone: what option structs that hold them
// (the live learner's, the node's) include, without the adapter and the forest.
#include <cstdint>

namespace btrf {

struct LeafAdaptationOptions {
  int reservoir_size = 64;      // samples kept per leaf, at most (memory: LeafAdapter::kBytesPerSample each)
  int pixels_per_frame = 1000;  // pixels with valid depth sampled per frame, each added to one leaf of every tree
  uint64_t seed = 1;            // same structure, frames, options and seed: same forest, whatever the threads
  int threads = 0;              // 0: all (OpenMP default)
  void validate() const;        // throws btrf::Error naming the bad field
};

}  // namespace btrf
