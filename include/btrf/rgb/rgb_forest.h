#pragma once
// The RGB-only regression forest (Meng et al. 2017, Outdoor Camera Relocalization): split nodes threshold
// one dimension of the (projected) SIFT descriptor; leaves hold the mean scene coordinate and the mean
// descriptor; prediction descends greedily and backtracks through the unexplored branches in order of
// |x_d - threshold| (Algorithm 1), the examined leaf with the nearest descriptor winning.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "btrf/forest/node_encoding.h"
#include "btrf/geometry/camera.h"
#include "btrf/geometry/pose_uncertainty.h"
#include "btrf/rgb/point_map.h"
#include "btrf/rgb/sift_features.h"

namespace btrf {

// Multi-view refinement of the training labels (btrf/rgb/label_triangulation.h). A depth label puts a keypoint
// on its colour ray at the depth read from an image that is not registered to colour (7-Scenes, most RGB-D
// drivers without registration): biased along the ray by centimetres. Each keypoint is matched to the
// keypoints of nearby training frames that lie near its label's projection (guided matching: descriptor
// ratio test within a search radius), and its label becomes the point that best fits all those rays, the
// depth label kept as a prior.
struct LabelTriangulationOptions {
  int neighbours = 6;                  // training frames searched per frame; 0: the depth labels as they are
  double min_baseline_m = 0.05;        // neighbour camera centres at least this far ...
  double max_baseline_m = 1.5;         // ... and at most this far
  double max_view_angle_deg = 40.0;    // between the optical axes
  double search_radius_px = 12.0;      // around the label's projection
  float max_descriptor_distance = 0.5f;  // RootSIFT L2
  float ratio = 0.8f;                    // best / second best within the radius
  double max_label_disagreement_m = 0.15;  // the matched keypoint's own depth label must be this close
  double pixel_sigma = 1.0;                // reprojection noise, pixels
  double depth_sigma_fraction = 0.02;      // prior on the depth label: sigma = this x depth
  double outlier_px = 3.0;                 // a ray farther than this from the fitted point is dropped
  double max_shift_m = 0.2;                // a fitted point farther from its label is not used
  void validate() const;                   // throws btrf::Error naming the bad field
};

struct RgbTrainingOptions {
  int num_trees = 5;
  int max_depth = 32;            // root has depth 0
  int balance_depth = 12;        // L_max: depth < L_max splits by the sample-balance objective
  int num_features = 16;         // candidate descriptor dimensions per node
  int min_samples_leaf = 1;      // a split leaves at least this many samples on each side
  double min_spread_m = 0.03;    // below L_max a node whose samples lie within this (sqrt V(S)) becomes a leaf
  int descriptor_dims = 64;      // 128: RootSIFT as is; fewer: PCA of RootSIFT learned from the training samples
  int max_samples_per_tree = 0;  // 0: every sample; else a random subset (without replacement) per tree
  // Training labels from RGB-D frames: keypoints whose 3x3 depth neighbourhood varies by more than this
  // fraction of the depth (an occlusion edge) are skipped.
  double max_depth_step = 0.05;
  SiftOptions sift;
  LabelTriangulationOptions triangulation;  // training only: not stored in the model file
  // Keep every training keypoint's point and descriptor in the model for the guided stage (point_map.h): about
  // 80 bytes per keypoint (16 MB on redkitchen). Measured: no gain on the interleaved split, +3 points on the
  // far-view split, +45 ms per frame; so off by default.
  bool point_map = false;
  uint64_t seed = 1;
  int threads = 0;        // 0: all; the model does not depend on it
  void validate() const;  // throws btrf::Error naming the bad field
};

struct RgbNode {
  uint16_t dim = 0;
  float threshold = 0.f;  // go left when x[dim] <= threshold
  int32_t child = -1;     // node_encoding.h: >= 0 the left child (right = child + 1); < 0 leaf -child - 1
  bool isLeaf() const { return isLeafChild(child); }
  int32_t leafIndex() const { return leafIndexOfChild(child); }
  static int32_t leafChild(int32_t leaf) { return childOfLeaf(leaf); }
};

struct RgbLeaf {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();  // mean scene coordinate, metres
  float spread = 0.f;                                  // sqrt of the mean squared distance to it
  uint32_t count = 0;
};

// Leaf descriptors are stored as int8 (value * 127, rounded): the mean descriptor, re-normalised to unit norm.
constexpr float kLeafDescriptorScale = 127.f;

struct RgbTree {
  std::vector<RgbNode> nodes;  // nodes[0] is the root
  std::vector<RgbLeaf> leaves;
  std::vector<int8_t> descriptors;  // leaves.size() * dims
};

struct RgbPredictionOptions {
  int max_leaves = 16;                   // N_max leaves examined per tree (1: greedy descent)
  float max_descriptor_distance = 0.5f;  // predictions whose nearest leaf descriptor is farther are dropped
  int threads = 0;
  void validate() const;
};

struct RgbPrediction {
  Eigen::Vector3f point = Eigen::Vector3f::Zero();
  float distance = 0.f;  // L2 distance between the query descriptor and the winning leaf's
  int32_t leaf = -1;
};

class RgbForest {
 public:
  RgbForest() = default;
  RgbForest(std::vector<RgbTree> trees, RgbTrainingOptions options, CameraModel camera,
            DescriptorProjection projection);
  const std::vector<RgbTree>& trees() const { return trees_; }
  const RgbTrainingOptions& trainingOptions() const { return options_; }
  const CameraModel& camera() const { return camera_; }  // colour camera of the training frames
  const DescriptorProjection& projection() const { return projection_; }
  int dims() const { return projection_.dims(); }
  size_t numTrees() const { return trees_.size(); }
  // As Forest::poseCalibration (geometry/pose_uncertainty.h); PoseCalibration::defaultRgbFit() by default.
  const PoseCalibration& poseCalibration() const { return calibration_; }
  void setPoseCalibration(const PoseCalibration& c) { calibration_ = c; }
  // Every training keypoint's scene coordinate and descriptor (btrf/rgb/point_map.h); empty in files of
  // format 2 and older, which then relocalize without the guided stage.
  const RgbPointMap& pointMap() const { return point_map_; }
  void setPointMap(RgbPointMap map);  // throws btrf::Error when its descriptor size is not dims()

  // One tree, one descriptor (dims() values): Algorithm 1. Returns the number of leaves examined.
  int predictTree(const RgbTree& tree, const float* descriptor, int max_leaves, RgbPrediction* out) const;
  // Every descriptor (n * dims() values) through every tree: out[i * numTrees() + t]. Returns leaves examined.
  int64_t predict(const std::vector<float>& descriptors, const RgbPredictionOptions& options,
                  std::vector<RgbPrediction>* out) const;

 private:
  std::vector<RgbTree> trees_;
  RgbTrainingOptions options_;
  CameraModel camera_;
  DescriptorProjection projection_;
  PoseCalibration calibration_ = PoseCalibration::defaultRgbFit();
  RgbPointMap point_map_;
};

// Training samples: RootSIFT of each keypoint and its scene coordinate.
struct RgbSampleSet {
  cv::Mat root_sift;                   // N x 128 CV_32F
  std::vector<Eigen::Vector3f> world;  // N
  std::vector<Eigen::Vector2f> pixels;  // N keypoint positions in their frame (empty when not known)
  int frames = 0;                      // frames that contributed
  int64_t keypoints = 0;               // keypoints detected (before the depth checks)
  void append(const RgbSampleSet& other);
};

// Samples of one RGB-D frame with pose: the SIFT keypoints with a valid depth. The depth image is looked up
// through depth_camera (the colour ray of the keypoint mapped to the depth image, both cameras at the same
// centre, the usual 7-Scenes assumption); the 3D point is the colour ray at that depth, mapped by the pose.
RgbSampleSet rgbSamplesFromRgbd(const cv::Mat& color, const cv::Mat& depth_m, const CameraModel& color_camera,
                                const CameraModel& depth_camera, const Eigen::Matrix4d& world_from_camera,
                                const RgbTrainingOptions& options);

// The point of one colour keypoint from a depth image (CV_32FC1, metres), as the samples above take it: the colour
// ray mapped to depth_camera's pixel grid, at the depth read there, in the colour camera's frame. False outside
// the image, on invalid depth, or on a depth edge (the 3x3 neighbourhood varies by more than max_depth_step x
// depth). The RGB-D pipeline's SIFT correspondences (RgbdRelocalizer with a SIFT forest) use it at query time, so
// their camera points are made as the forest's labels were.
bool keypointCameraPoint(const Eigen::Vector2f& pixel, const cv::Mat& depth_m, const CameraModel& color_camera,
                         const CameraModel& depth_camera, double max_depth_step, Eigen::Vector3d* p_camera);

struct RgbTrainingSummary {
  double seconds = 0.0;
  int64_t samples = 0;  // training samples (over all trees, after subsampling)
  int64_t nodes = 0;
  int64_t leaves = 0;
  int max_depth = 0;
};

// Learns the descriptor projection and trains the trees. Throws btrf::Error when there are fewer than
// 2 * min_samples_leaf samples. The same samples, options and seed give the same forest whatever the threads.
RgbForest trainRgbForest(const RgbSampleSet& samples, const CameraModel& camera, const RgbTrainingOptions& options,
                         RgbTrainingSummary* summary = nullptr);

}  // namespace btrf
