#pragma once
// The RGB-D estimator for preemptive RANSAC: each pixel has a camera point (from depth) and one predicted
// scene coordinate per tree; a pixel is an inlier when its nearest prediction lies within the threshold of
// the transformed camera point (Shotton et al. 2013).
#include <vector>

#include <Eigen/Core>

#include "btrf/geometry/pose.h"
#include "btrf/ransac/kabsch.h"

namespace btrf {

struct KabschEstimatorOptions {
  double inlier_threshold_m = 0.1;
  double rigidity_tolerance_m = 0.05;  // |camera distance - world distance| allowed per sample pair
  double min_sample_spread_m = 0.02;   // sampled camera points closer than this are degenerate
  void validate() const;
};

class KabschEstimator {
 public:
  using Model = Pose;  // world_from_camera
  static constexpr int kSampleSize = 3;
  static Pose worldFromCamera(const Model& model) { return model; }

  // camera_points: N points; world_points: N * per_pixel predictions, pixel-major.
  KabschEstimator(const std::vector<Eigen::Vector3f>& camera_points, const std::vector<Eigen::Vector3f>& world_points,
                  int per_pixel, const KabschEstimatorOptions& options);

  size_t numSampleable() const { return world_.size(); }
  size_t numData() const { return camera_.size(); }
  bool solveMinimal(const size_t* sample, Model* model) const;
  bool isInlier(const Model& model, size_t i) const { return residual2(model, i) < threshold2_; }
  bool refit(const std::vector<size_t>& inliers, Model* model) const;

  // Batch scoring (optional in the estimator concept; the preemptive driver uses it when present): the data of
  // one preemptive round gathered once, structure of arrays, then scored against each hypothesis in loops that
  // the compiler vectorizes.
  struct Batch {
    std::vector<size_t> data;
    std::vector<float> camera;  // 3 rows of data.size(): x..., y..., z...
    std::vector<float> world;   // per_pixel blocks of 3 rows of data.size()
  };
  void makeBatch(const size_t* data, size_t count, Batch* batch) const;
  // Appends to *inliers the data items of the batch that are inliers of the model.
  void batchInliers(const Model& model, const Batch& batch, std::vector<size_t>* inliers) const;

  // Incremental refit (optional in the estimator concept; the preemptive driver uses it when present): the moments
  // of a hypothesis's inliers so far, so that each preemptive round adds only its new inliers instead of refitting
  // on all of them again (preemptive RANSAC's refits were most of its time). Each inlier enters with the
  // prediction nearest its transformed camera point under the model it was found with.
  struct RefitState {
    KabschMoments moments;   // about the origins below
    Eigen::Vector3f origin_camera = Eigen::Vector3f::Zero();
    Eigen::Vector3f origin_world = Eigen::Vector3f::Zero();
  };
  // Adds `count` new inliers of *model to *state, then refits *model on all of them; false (model unchanged) with
  // fewer than 3 or degenerate points, as refit.
  bool refitIncremental(const size_t* inliers, size_t count, RefitState* state, Model* model) const;

  // Squared distance from the transformed camera point to its nearest prediction; `which` gets its index.
  float residual2(const Model& model, size_t i, int* which = nullptr) const;

 private:
  const std::vector<Eigen::Vector3f>& camera_;
  const std::vector<Eigen::Vector3f>& world_;
  int per_pixel_;
  KabschEstimatorOptions options_;
  float threshold2_;
};

}  // namespace btrf
