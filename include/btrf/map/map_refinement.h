#pragma once
// The pose refined against the scene's geometry: the query depth's points, moved by the pose, are pulled onto the
// surfaces of the model's map (map_cloud.h: the training frames' depth) by point-to-plane Gauss-Newton, with the
// pose the forest (or the keypoint stage) found as a Gaussian prior. Where the map pins the pose (surfaces facing
// several ways) the geometry decides; where it lets the pose slide (one plane, a corridor), the prior keeps it
// (docs/results.md, "Refined against the training map").
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "btrf/geometry/camera.h"
#include "btrf/geometry/pose.h"
#include "btrf/geometry/pose_uncertainty.h"
#include "btrf/map/map_cloud.h"
#include "btrf/map/map_refinement_options.h"

namespace btrf {

struct MapRefinementOutcome {
  int points = 0;         // query points matched to the map in the last step (0: none)
  bool applied = false;   // the pose was moved
  double shift_m = 0.0;   // how far it moved (camera centre), metres
  double turn_deg = 0.0;  // and turned
  double residual_rms_m = 0.0;  // RMS point-to-plane distance of the matched points in the last step (at its start)
  // (J^T W J / sigma^2 + prior information)^-1 at the refined pose: its Gauss-Newton covariance (world side, every
  // matched point counted as an independent measurement), when applied. Not the pose's covariance in the pipeline
  // (too confident where the map misses part of the view: RgbdRelocalizer::runMapRefinement); a non-finite one
  // (a singular system) leaves the pose where it was.
  Covariance6d covariance = Covariance6d::Identity();
};

// How much of a frame the map explains at a pose (MapRefiner::agreement).
struct MapAgreement {
  int valid = 0;      // query points with depth and a surface normal from their depth neighbours
  int explained = 0;  // of them: within inlier_m of the map's surface, the normals agreeing
  int explained_fine = 0;  // and within fine_m
  // The map seen from the pose (its points splatted into a coarse depth image, options.render_stride pixels a
  // cell) against the frame's depth at each cell's centre: cells where both have depth, the two agree (within
  // 5 cm or 3 %), or the frame sees through a surface of the map (farther than it).
  int rendered = 0, consistent = 0, behind = 0;
  double share() const { return valid > 0 ? static_cast<double>(explained) / valid : 0.0; }
  double fineShare() const { return valid > 0 ? static_cast<double>(explained_fine) / valid : 0.0; }
  double visibility() const { return rendered > 0 ? static_cast<double>(consistent) / rendered : 0.0; }
  double seenThrough() const { return rendered > 0 ? static_cast<double>(behind) / rendered : 0.0; }
};

// Point pairs the refinement holds beside the geometry: camera point i should land on world point i.
struct PointPairs {
  std::vector<Eigen::Vector3f> camera, world;
};

class MapRefiner {
 public:
  // cloud: world points of the scene (a model's map). Normals from the neighbours within normal_radius_m. Throws
  // btrf::Error with fewer than 100 finite points.
  explicit MapRefiner(const MapCloud& cloud, double normal_radius_m = kMapNormalRadiusM);
  // With the points' normals given (computeMapNormals, or as loadMapCloud read them: one per point; a point whose
  // normal is not finite is dropped); normals of another size than the cloud are computed instead.
  MapRefiner(const MapCloud& cloud, const MapNormals& normals, double normal_radius_m = kMapNormalRadiusM);
  ~MapRefiner();
  MapRefiner(const MapRefiner&) = delete;
  MapRefiner& operator=(const MapRefiner&) = delete;
  size_t size() const;

  // depth_m: CV_32FC1 metres seen by camera (NaN or <= 0 invalid); *world_from_camera: the pose to refine, in
  // place; prior_covariance: its 6x6 world-side covariance (x, y, z, rot x, rot y, rot z); threads: OpenMP threads
  // (0: all). Thread-safe.
  // pairs (may be null): correspondences (the pose's inliers) in the objective beside the point-to-plane terms,
  // each a 3-D residual of noise options.correspondence_sigma_m (0: not used).
  MapRefinementOutcome refine(const cv::Mat& depth_m, const CameraModel& camera, const Covariance6d& prior_covariance,
                              const MapRefinementOptions& options, Pose* world_from_camera, int threads = 0,
                              const PointPairs* pairs = nullptr) const;

  // The share of the frame's points (every options.pixel_stride-th pixel with depth and a normal) that lie, moved
  // by world_from_camera, within options.inlier_m of the map's surface with normals agreeing. Thread-safe.
  MapAgreement agreement(const cv::Mat& depth_m, const CameraModel& camera, const Pose& world_from_camera,
                         const PoseVerifierOptions& options, int threads = 0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The refiner over a map (normals computed where they are not given, or not one per point), or null with *why set
// when the map is too small or too coarse for surface normals (fewer than 100 points with a normal from their
// neighbours within 6 cm, e.g. btrf_train --map-voxel 0.1).
std::shared_ptr<const MapRefiner> makeMapRefiner(const MapCloud& map, std::shared_ptr<const MapNormals>* normals,
                                                 std::string* why);

// "btrf: warning: MAP: not used for the map refinement (WHY); the poses are not refined": what the loaders and
// btrf_train print (stderr) for a map that makeMapRefiner refused.
std::string mapNotRefinedWarning(const std::string& map_path, const std::string& why);

// The map beside a model (mapPathFor) with its normals and refiner; all null when there is no such file. The map's
// stored normals are used (computed when the file has none: a map written before 2026-12-25). Throws btrf::Error
// naming the file when it exists but cannot be read. A readable map that makeMapRefiner refuses is kept, without a
// refiner, and mapNotRefinedWarning goes to stderr: the model loads and its poses are not refined.
struct MapBeside {
  std::shared_ptr<const MapCloud> cloud;
  std::shared_ptr<const MapNormals> normals;
  std::shared_ptr<const MapRefiner> refiner;
};
MapBeside openMapBeside(const std::string& model_path);
// openMapBeside(model_path).refiner.
std::shared_ptr<const MapRefiner> openMapRefiner(const std::string& model_path);

}  // namespace btrf
