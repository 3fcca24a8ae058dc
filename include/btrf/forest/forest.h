#pragma once
// The regression forest and its prediction with backtracking (Meng et al. 2017, Algorithm 1).
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "btrf/forest/features.h"
#include "btrf/forest/keypoint_map.h"
#include "btrf/forest/training_options.h"
#include "btrf/forest/tree.h"
#include "btrf/geometry/camera.h"
#include "btrf/geometry/depth_registration.h"
#include "btrf/geometry/pose_uncertainty.h"

namespace btrf {

struct PredictionOptions {
  int max_leaves = 16;       // N_max: leaves examined per tree at most (1 = plain greedy descent); the paper's 16
  float offset_scale = 1.f;  // multiplies the feature offsets: f_query / f_train when the focal lengths differ
  int threads = 0;           // 0: all (OpenMP default)
  // Weight of the three DC values (patch mean intensity per channel) in the descriptor distance. Mean
  // intensity changes with exposure and lighting between frames; on 7-Scenes redkitchen comparing the 57
  // AC values alone (weight 0) makes backtracking pay off (see README, Results).
  float descriptor_dc_weight = 0.f;
  // Adaptive backtracking: stop when the nearest unexplored branch is more than this many grey levels from
  // its threshold (infinity, or anything above 510: the paper's fixed N_max). With 4, on 7-Scenes redkitchen,
  // 4.0 leaves per tree are examined instead of 16 (forest 2.9x faster) and 98.8 % of the frames are within
  // 5 cm / 5 deg instead of 97.2 % (README, Performance).
  float max_margin = 4.f;
  void validate() const;
};

// One tree's answer for one pixel: the examined leaf whose descriptor is nearest the query's. Leaves without
// samples (count 0: a forest being refilled by LeafAdapter) never win; when every examined leaf is empty the
// tree predicts nothing: leaf -1, point NaN.
struct TreePrediction {
  Eigen::Vector3f point = Eigen::Vector3f::Zero();
  float distance = 0.f;  // descriptor distance of the winning leaf (see descriptor_dc_weight; 0 when N_max = 1)
  int32_t leaf = -1;
  bool valid() const { return leaf >= 0; }
};

struct PredictionStats {
  double descriptor_ms = 0.0;
  double forest_ms = 0.0;
  int64_t leaves_examined = 0;
};

class Forest {
 public:
  Forest() = default;
  Forest(std::vector<Tree> trees, TrainingOptions options, CameraModel camera)
      : trees_(std::move(trees)), options_(std::move(options)), camera_(camera) {
    for (const Tree& t : trees_)
      for (const TreeLeaf& l : t.leaves) has_empty_leaves_ = has_empty_leaves_ || l.count == 0;
  }

  const std::vector<Tree>& trees() const { return trees_; }
  const TrainingOptions& trainingOptions() const { return options_; }
  const CameraModel& camera() const { return camera_; }
  size_t numTrees() const { return trees_.size(); }
  // How the pipeline turns its Gauss-Newton covariance into a calibrated one (geometry/pose_uncertainty.h):
  // fitted by btrf_train's cross-validation, PoseCalibration::defaultFit() otherwise.
  const PoseCalibration& poseCalibration() const { return calibration_; }
  void setPoseCalibration(const PoseCalibration& c) { calibration_ = c; }
  // The registration of the training frames' depth to their colour camera (camera()), when btrf_train registered
  // it (7-Scenes: geometry/depth_registration.h): a query's depth must be registered the same way. nullopt: the
  // depth was used as registered.
  const std::optional<DepthRegistration>& depthRegistration() const { return registration_; }
  void setDepthRegistration(const std::optional<DepthRegistration>& r) { registration_ = r; }
  // The training keyframes' SIFT keypoints (forest/keypoint_map.h); null or empty: none (models before format 7,
  // trained with --keypoint-map 0, adapted or learned live).
  const std::shared_ptr<const KeypointMap>& keypointMap() const { return keypoint_map_; }
  void setKeypointMap(std::shared_ptr<const KeypointMap> m) { keypoint_map_ = std::move(m); }
  bool hasKeypointMap() const { return keypoint_map_ && !keypoint_map_->empty(); }
  // The model format 8 flag: true when poseCalibration() was fitted on poses refined against the map of the training
  // frames. Kept in the file and read back; nothing sets it now (btrf_train fits the calibration on the forest's
  // poses, and a refined pose keeps that covariance) and the pipeline does not read it.
  bool calibratedWithMapRefinement() const { return calibrated_with_map_refinement_; }
  void setCalibratedWithMapRefinement(bool b) { calibrated_with_map_refinement_ = b; }
  // True when some leaf has no sample (never for a trained forest: every leaf holds min_samples_leaf).
  bool hasEmptyLeaves() const { return has_empty_leaves_; }

  // Predicts for every pixel each tree's winner: out[i * numTrees() + t]. The colour image is 8-bit BGR
  // (the training convention). Pixels must lie inside the image with a valid positive depth.
  void predict(const cv::Mat& color, const std::vector<PixelSample>& pixels, const PredictionOptions& options,
               std::vector<TreePrediction>* out, PredictionStats* stats = nullptr) const;

  // One tree, one pixel: Algorithm 1. query.descriptor may be null when max_leaves == 1. Returns the number
  // of leaves examined. Unexplored branches met in every traversal (not only the first path) are queued
  // by |f(p) - threshold|; backtracking stops after max_leaves leaves, or when the smallest queued margin
  // exceeds max_margin.
  struct Query {
    PixelSample pixel;
    float inv_depth = 1.f;                        // offset_scale / D(p)
    const QueryDescriptor* descriptor = nullptr;  // quantizeQuery() of the pixel's WHT descriptor
  };
  int predictTree(const Tree& tree, const cv::Mat& color, const Query& query, const PredictionOptions& options,
                  TreePrediction* out) const;
  // The same for `count` queries (at most kPredictionChunk), kPredictionGroup of them in flight at a time
  // (backtrackGroup: the same results, their memory accesses interleaved); out[q] for queries[q]. Returns the
  // leaves examined, all queries.
  static constexpr int kPredictionGroup = 4;
  static constexpr int kPredictionChunk = 64;
  int predictGroup(const Tree& tree, const cv::Mat& color, const Query* queries, int count,
                   const PredictionOptions& options, TreePrediction* const* out) const;

 private:
  std::vector<Tree> trees_;
  TrainingOptions options_;
  CameraModel camera_;
  PoseCalibration calibration_ = PoseCalibration::defaultFit();
  std::optional<DepthRegistration> registration_;
  bool calibrated_with_map_refinement_ = false;
  std::shared_ptr<const KeypointMap> keypoint_map_;
  bool has_empty_leaves_ = false;
};

}  // namespace btrf
