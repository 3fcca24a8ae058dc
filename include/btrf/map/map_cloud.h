#pragma once
// The scene as a point cloud a person can look at: the training frames' depth, in the model's world frame,
// coloured, voxel-filtered with PCL (pcl::VoxelGrid). btrf_train writes it beside the model (mapPathFor), the
// nodelet publishes it on ~map_cloud, btrf_export_map writes it as a PCD file.
#include <cstdint>
#include <string>

#include <Eigen/Core>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "btrf/geometry/frame.h"

namespace btrf {

using MapCloud = pcl::PointCloud<pcl::PointXYZRGB>;
// One surface normal per map point (unit; NaN where the neighbourhood gives none), for the map refinement.
using MapNormals = pcl::PointCloud<pcl::Normal>;
// The neighbourhood of a map point's normal (the map refinement's; 3 voxels of the default filter).
constexpr double kMapNormalRadiusM = 0.06;

struct MapCloudOptions {
  double voxel_m = 0.02;  // voxel edge of the filter (one point per voxel: the centroid of its points)
  int pixel_stride = 4;   // every stride-th pixel in u and v of each frame
  double max_depth_m = 6.0;  // farther depth readings (noisy on structured-light and ToF cameras) are left out
  void validate() const;  // throws btrf::Error
};

// Accumulates frames; the points are voxel-filtered every `flush_points` so that memory stays near the size of the
// filtered map, whatever the number of frames.
class MapCloudBuilder {
 public:
  explicit MapCloudBuilder(const MapCloudOptions& options = {});
  // Adds the frame's valid depth pixels (frame.depth, metres) as world points, world_from_camera * p, coloured
  // from frame.color (BGR). Throws btrf::Error for an invalid frame or a non-finite pose.
  void add(const RgbdFrame& frame, const Eigen::Matrix4d& world_from_camera);
  int64_t frames() const { return frames_; }
  // The voxel-filtered cloud of everything added (frame_id-free; dense, unorganized).
  MapCloud cloud() const;

 private:
  void flush();
  MapCloudOptions options_;
  MapCloud filtered_, pending_;
  int64_t frames_ = 0;
};

// The map file of a model: scene.btrf -> scene.map.pcd (same folder; any other name gets .map.pcd appended).
std::string mapPathFor(const std::string& model_path);

// The points' surface normals from their neighbours within radius_m (pcl::NormalEstimationOMP, all cores); NaN for a
// non-finite point or one without enough neighbours. The costly part of opening a map (about 6 s for 1.1 million
// points on 2 cores): saveMapCloud stores them so that loading does not compute them again.
MapNormals computeMapNormals(const MapCloud& cloud, double radius_m = kMapNormalRadiusM);

// Binary PCD with x y z rgb and the points' normals (normal_x normal_y normal_z curvature: computeMapNormals when
// not given), written to PATH.partial and renamed (an existing file is replaced only by a complete one).
void saveMapCloud(const std::string& path, const MapCloud& cloud);
void saveMapCloud(const std::string& path, const MapCloud& cloud, const MapNormals& normals);
// Throws btrf::Error naming the file when it cannot be read or holds no x y z rgb points. normals, when given,
// receives the stored normals, one per point, or is left empty when the file has none (maps written before
// 2026-12-25, or by another program).
MapCloud loadMapCloud(const std::string& path, MapNormals* normals = nullptr);

}  // namespace btrf
