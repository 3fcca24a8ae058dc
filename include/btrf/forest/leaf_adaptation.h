#pragma once
// Online leaf adaptation (Cavallari et al., CVPR 2017, "On-the-fly adaptation of regression forests for online
// camera relocalisation"): the split nodes of a forest trained on any scene are kept, its leaves are emptied and
// refilled from live frames with known pose. Each leaf keeps a bounded reservoir of samples (scene coordinate and
// WHT descriptor, reservoir sampling once full); a leaf whose reservoir changed is dirty, and updateLeaves()
// recomputes a bounded number of dirty leaves with the trainer's statistic (leaf_statistics.h: densest mode
// within TrainingOptions::leaf_mode_radius_m or mean, spread, and the mean descriptor).
#include <cstdint>
#include <deque>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "btrf/forest/forest.h"
#include "btrf/forest/leaf_adaptation_options.h"
#include "btrf/geometry/frame.h"

namespace btrf {

struct LeafAdaptationStats {
  int64_t frames = 0;         // frames added since construction or reset()
  int64_t leaves_total = 0;   // over all trees
  int64_t leaves_filled = 0;  // leaves with samples whose statistics are computed (they can be predicted)
  int64_t leaves_dirty = 0;   // leaves waiting for updateLeaves()
  int64_t samples = 0;        // samples held in the reservoirs
  int64_t samples_seen = 0;   // samples that reached a leaf, replaced ones included
  int64_t bytes = 0;          // memory held by the reservoirs (capacity), the per-leaf bookkeeping included
};

class LeafAdapter {
 public:
  // Scene coordinate (3 floats) and 60 descriptor values quantized to int16 on the query grid (quantizeQuery).
  static constexpr int64_t kBytesPerSample = 3 * 4 + kDescriptorSize * 2;

  // Keeps the structure's split nodes, camera and training options; every leaf starts empty.
  LeafAdapter(const Forest& structure, const LeafAdaptationOptions& options);

  // Samples options.pixels_per_frame pixels with valid depth, descends each tree greedily (the feature offsets
  // scaled by frame fx / structure fx, as in prediction) and adds (world_from_camera * camera point, descriptor)
  // to the reached leaf's reservoir. Returns the number of pixels added (each to one leaf per tree). Throws
  // btrf::Error for a frame without depth, an invalid frame or a pose that is not a finite rigid transform.
  int64_t addFrame(const RgbdFrame& frame, const Eigen::Matrix4d& world_from_camera);

  // Recomputes up to max_leaves dirty leaves, oldest first (<= 0: all). Returns the number recomputed.
  int64_t updateLeaves(int64_t max_leaves);

  // The structure with the leaves as last computed: what RgbdRelocalizer and saveForest take. Leaves without
  // samples (or not yet updated) have count 0 and are never predicted (TreePrediction). It keeps the structure's
  // pose calibration (the covariance fit and the wrong-pose acceptance bars its training cross-validated), not its
  // depth registration: the frames that fill the leaves say how their depth was read (btrf_adapt sets it).
  Forest forest() const;
  LeafAdaptationStats stats() const;
  // Empties every leaf again (and restarts the seed's random streams).
  void reset();

 private:
  struct Reservoir {
    std::vector<Eigen::Vector3f> points;
    std::vector<int16_t> descriptors;  // kDescriptorSize per sample
    uint64_t seen = 0;                 // samples that reached the leaf
    bool dirty = false;
  };
  void insert(int tree, int32_t leaf, const Eigen::Vector3f& point, const int16_t* descriptor);
  void recompute(int tree, int32_t leaf);

  std::vector<Tree> trees_;
  TrainingOptions training_;
  CameraModel camera_;
  PoseCalibration calibration_;
  LeafAdaptationOptions options_;
  std::vector<std::vector<Reservoir>> reservoirs_;  // [tree][leaf]
  std::deque<std::pair<int, int32_t>> dirty_;       // (tree, leaf), in the order they became dirty
  std::mt19937_64 rng_;                             // reservoir replacement
  int64_t frames_ = 0;
  int64_t samples_seen_ = 0;
};

}  // namespace btrf
