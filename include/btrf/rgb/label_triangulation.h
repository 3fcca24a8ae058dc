#pragma once
// Multi-view refinement of RGB training labels (LabelTriangulationOptions in btrf/rgb/rgb_forest.h): each
// keypoint's depth label is replaced by the 3D point that best fits its own colour ray, the rays of the
// keypoints of nearby training frames it matches (guided matching around the label's projection), and the
// depth label as a prior; the camera poses are fixed (a bundle adjustment of points only).
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "btrf/geometry/camera.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

struct LabelTriangulationStats {
  int64_t samples = 0;       // labels considered
  int64_t refined = 0;       // labels replaced by a multi-view fit
  int64_t observations = 0;  // rays used by the refined labels, their own included
  double median_shift_m = 0.0;  // median distance between a refined label and its depth label
};

// frames[k]: the samples of one training frame (pixels filled, as rgbSamplesFromRgbd does) seen by `camera`
// at world_from_camera[k]. Rewrites frames[k].world in place; frames without pixels are left as they are.
// Deterministic whatever the thread count. Throws btrf::Error when the sizes disagree.
LabelTriangulationStats triangulateLabels(std::vector<RgbSampleSet>* frames,
                                          const std::vector<Eigen::Matrix4d>& world_from_camera,
                                          const CameraModel& camera, const LabelTriangulationOptions& options);

}  // namespace btrf
