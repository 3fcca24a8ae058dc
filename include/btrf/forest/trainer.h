#pragma once
// Forest training (Meng et al. 2017, sec. III-B): per node, random candidate features and thresholds; the
// sample-balance objective |L - R| / (L + R) at depth < L_max, the spatial-variance objective
// sum_d |S_d| / |S| V(S_d) below; leaves keep the mean scene coordinate and the mean WHT descriptor.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "btrf/forest/forest.h"
#include "btrf/forest/training_options.h"
#include "btrf/forest/tree_grower.h"  // balanceObjective, varianceObjective
#include "btrf/geometry/frame.h"
#include "btrf/util/seed.h"  // mixSeed: per-tree and per-node seeds

namespace btrf {

struct TrainingProgress {
  int tree = 0;  // tree being trained (0-based)
  int num_trees = 0;
  int depth = 0;         // level just finished
  int64_t nodes = 0;     // nodes of this tree so far
  int64_t samples = 0;   // samples of this tree
  double seconds = 0.0;  // since training started
  std::string stage;     // "sampling", "level", "leaves", "done"
};
using ProgressCallback = std::function<void(const TrainingProgress&)>;

struct TrainingSummary {
  double seconds = 0.0;
  int64_t samples = 0;  // over all trees
  int64_t nodes = 0;
  int64_t leaves = 0;
  int max_depth = 0;
};

// Trains a forest on frames with colour, depth and ground-truth pose (frames without pose or depth throw
// btrf::Error). The camera of the first frame is stored in the forest. The same frames, options and seed
// give the same forest whatever the thread count. progress, when set, is called from the calling thread.
Forest trainForest(const std::vector<RgbdFrame>& frames, const TrainingOptions& options,
                   const ProgressCallback& progress = {}, TrainingSummary* summary = nullptr);

}  // namespace btrf
