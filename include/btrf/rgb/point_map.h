#pragma once
// The RGB model's point map: every training keypoint's scene coordinate with its (projected) descriptor, kept
// beside the forest for a second, guided matching stage at query time (as Active Search, Sattler et al.,
// matches around a first pose): the forest and RANSAC give a first pose; the map points are projected with
// it, each query keypoint is matched only against the points that land within a radius of it (descriptor
// ratio test against a distinct point), and the pose is refit on those matches. The forest's leaves average
// the positions of up to a few centimetres of samples; the map keeps each keypoint's own.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "btrf/geometry/camera.h"
#include "btrf/geometry/pose.h"

namespace btrf {

struct RgbPointMap {
  std::vector<Eigen::Vector3f> positions;  // metres, world frame
  std::vector<int8_t> descriptors;         // positions.size() x dims, unit descriptor x kLeafDescriptorScale
  int dims = 0;
  bool empty() const { return positions.empty(); }
  size_t size() const { return positions.size(); }
};

struct GuidedMatchingOptions {
  double radius_px = 10.0;              // search radius around each keypoint; 0: no guided stage
  float ratio = 0.8f;                   // best / second best (a distinct point) descriptor distance
  float max_descriptor_distance = 0.7f;  // on the unit descriptors
  double distinct_m = 0.05;             // a second candidate this close to the best is the same point
  double inlier_px = 4.0;               // reprojection error of a match kept in the refit
  int rounds = 2;                       // match, refit; the next round with half the radius
  int min_matches = 30;                 // fewer inlier matches keep the first pose
  void validate() const;                // throws btrf::Error naming the bad field
};

struct GuidedMatches {
  std::vector<Eigen::Vector2d> pixels;
  std::vector<Eigen::Vector3d> world;
};

// One matching round: the query keypoints (pixels, n x dims unit descriptors) against the map points that
// camera_from_world projects within options.radius_px (radius_px argument) of them.
GuidedMatches guidedMatches(const RgbPointMap& map, const std::vector<Eigen::Vector2f>& pixels,
                            const std::vector<float>& descriptors, const CameraModel& camera,
                            const Pose& camera_from_world, const GuidedMatchingOptions& options, double radius_px);

// The guided stage: rounds of guidedMatches and a Levenberg-Marquardt refit on the matches within inlier_px.
// Returns false (camera_from_world unchanged) when the map is empty, the stage is off or fewer than
// min_matches inlier matches remain; else updates the pose and fills *inliers with the final inlier matches.
bool guidedRefine(const RgbPointMap& map, const std::vector<Eigen::Vector2f>& pixels,
                  const std::vector<float>& descriptors, const CameraModel& camera,
                  const GuidedMatchingOptions& options, int lm_iterations, Pose* camera_from_world,
                  GuidedMatches* inliers);

}  // namespace btrf
