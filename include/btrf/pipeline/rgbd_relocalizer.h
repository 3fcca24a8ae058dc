#pragma once
// The RGB-D pipeline: sampled pixels with depth -> WHT descriptors -> forest with backtracking -> Kabsch in
// preemptive RANSAC -> refinement on the inliers (Meng et al. 2017, section III).
#include <memory>
#include <string>

#include <Eigen/Core>

#include "btrf/forest/forest.h"
#include "btrf/pipeline/forest_relocalizer.h"
#include "btrf/pipeline/rgbd_options.h"
#include "btrf/rgb/keypoint_matching.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

class MapRefiner;  // btrf/map/map_refinement.h
class RgbRelocalizer;  // btrf/pipeline/rgb_relocalizer.h
struct PointPairs;

class RgbdRelocalizer : public ForestRelocalizer<RgbdRelocalizer, Forest, RgbdRelocalizerOptions> {
 public:
  static constexpr ModelKind kKind = ModelKind::kRgbd;
  static const RgbdRelocalizerOptions& ownOptions(const PipelineOptions& o) { return o.rgbd; }
  // sift (may be null): a SIFT forest of the same scene (an RGB model, trained on the same world frame). Its
  // keypoints' predictions, with the query depth at the keypoint (keypointCameraPoint, as its labels were made),
  // join the pixel-comparison forest's correspondences in the same Kabsch RANSAC: scale- and rotation-invariant
  // keypoints reach views that pixel comparisons do not (docs/results.md, "Both forests in one RANSAC"). With the
  // verifier and options.sift_candidate, it gives a candidate pose of its own instead (the RGB-only pipeline on it).
  // map (may be null): the scene's map (openMapRefiner: the map file beside the model); every accepted pose is
  // refined against it (options.map_refinement).
  // keypoints: the kd-tree over the forest's keypoint map (forest/keypoint_map.h); null: built here when the
  // forest has a map (withOptions passes its own on, so that a change of options does not rebuild it).
  RgbdRelocalizer(std::shared_ptr<const Forest> forest, const RgbdRelocalizerOptions& options,
                  std::shared_ptr<const RgbForest> sift = nullptr,
                  std::shared_ptr<const KeypointMatcher> keypoints = nullptr,
                  std::shared_ptr<const MapRefiner> map = nullptr);
  using Relocalizer::relocalize;
  RelocalizationResult relocalize(const RgbdFrame& frame, const PosePrior* prior) const override;
  bool needsDepth() const override { return true; }
  std::optional<DepthRegistration> depthRegistration() const override { return forest().depthRegistration(); }
  std::string describe() const override;
  std::shared_ptr<const Relocalizer> withOptions(const PipelineOptions& options) const override {
    return std::make_shared<const RgbdRelocalizer>(forest_, ownOptions(options), sift_, keypoints_, map_);
  }

 private:
  // After the forest: the keypoint stage when the model has a map and the forest's outcome calls for it
  // (options.keypoints.below_inlier_ratio); its pose replaces *r's when it has one, else *r stays.
  void runKeypointStage(const RgbdFrame& frame, const PosePrior* prior, RelocalizationResult* r) const;
  // Last: an accepted pose refined against the map (when there is one and options.map_refinement.enabled); a
  // refined pose outside the prior (which the pose before it passed) goes back to the pose before it.
  void runMapRefinement(const RgbdFrame& frame, const PosePrior* prior, RelocalizationResult* r) const;
  // With a map and options.verifier.enabled: the verifier replaces the two steps above. *r is the forest's outcome
  // (forest_pairs its inlier correspondences); the keypoint stage adds its candidate, each candidate is refined,
  // and the one the map explains best is given, or none (options.verifier).
  bool verifies() const;
  void verify(const RgbdFrame& frame, const PosePrior* prior, RelocalizationResult* r, PointPairs* forest_pairs) const;
  // The steps after the forest: verify, or the keypoint stage and the refinement (forest_pairs: the forest pose's
  // inlier correspondences, empty without one).
  void finish(const RgbdFrame& frame, const PosePrior* prior, RelocalizationResult* r, PointPairs* forest_pairs) const;
  // The SIFT forest's own pose as a verifier candidate: true with a SIFT forest, the verifier and sift_candidate.
  bool siftCandidate() const;
  std::shared_ptr<const RgbForest> sift_;
  std::shared_ptr<const RgbRelocalizer> sift_stage_;  // the RGB-only pipeline on sift_ (null without one)
  std::shared_ptr<const KeypointMatcher> keypoints_;
  std::shared_ptr<const MapRefiner> map_;
};

// Covariance of a world_from_camera pose fitted to point pairs (see RelocalizationResult::covariance).
Eigen::Matrix<double, 6, 6> rigidPoseCovariance(const Pose& world_from_camera, const Eigen::Matrix3Xd& camera_points,
                                                const Eigen::Matrix3Xd& world_points);

}  // namespace btrf
