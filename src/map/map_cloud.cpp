#include "btrf/map/map_cloud.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <vector>

#include <pcl/common/io.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>

#include "btrf/error.h"

namespace btrf {
namespace {

constexpr size_t kFlushPoints = 2000000;  // pending points before a filter pass (about 64 MB)

MapCloud voxelFilter(const MapCloud& in, double voxel_m) {
  MapCloud out;
  if (in.empty()) return out;
  pcl::VoxelGrid<pcl::PointXYZRGB> grid;
  grid.setInputCloud(in.makeShared());
  const float leaf = static_cast<float>(voxel_m);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.filter(out);
  return out;
}

}  // namespace

void MapCloudOptions::validate() const {
  if (!(voxel_m > 0.0) || !std::isfinite(voxel_m))
    throw Error("map voxel size must be > 0 (got " + std::to_string(voxel_m) + ")");
  if (pixel_stride < 1) throw Error("map pixel stride must be >= 1");
  if (!(max_depth_m > 0.0)) throw Error("map max depth must be > 0");
}

MapCloudBuilder::MapCloudBuilder(const MapCloudOptions& options) : options_(options) {
  options_.validate();
}

void MapCloudBuilder::add(const RgbdFrame& frame, const Eigen::Matrix4d& world_from_camera) {
  frame.validate();
  if (frame.depth.empty()) throw Error("map: frame " + frame.name + " has no depth");
  if (!world_from_camera.allFinite()) throw Error("map: frame " + frame.name + " has a non-finite pose");
  const Eigen::Matrix3d r = world_from_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = world_from_camera.topRightCorner<3, 1>();
  const int s = options_.pixel_stride;
  for (int v = 0; v < frame.depth.rows; v += s) {
    const float* d = frame.depth.ptr<float>(v);
    const cv::Vec3b* c = frame.color.ptr<cv::Vec3b>(v);
    for (int u = 0; u < frame.depth.cols; u += s) {
      const float z = d[u];
      if (!(z > 0.f) || !std::isfinite(z) || z > options_.max_depth_m) continue;
      const Eigen::Vector3d w = r * frame.camera.unproject(u, v, z) + t;
      pcl::PointXYZRGB p;
      p.x = static_cast<float>(w.x());
      p.y = static_cast<float>(w.y());
      p.z = static_cast<float>(w.z());
      p.b = c[u][0];
      p.g = c[u][1];
      p.r = c[u][2];
      pending_.push_back(p);
    }
  }
  ++frames_;
  if (pending_.size() >= kFlushPoints) flush();
}

void MapCloudBuilder::flush() {
  if (pending_.empty()) return;
  pending_ += filtered_;
  filtered_ = voxelFilter(pending_, options_.voxel_m);
  pending_.clear();
}

MapCloud MapCloudBuilder::cloud() const {
  MapCloud all = pending_;
  all += filtered_;
  MapCloud out = voxelFilter(all, options_.voxel_m);
  out.width = static_cast<uint32_t>(out.size());
  out.height = 1;
  out.is_dense = true;
  return out;
}

std::string mapPathFor(const std::string& model_path) {
  const std::filesystem::path p(model_path);
  if (p.extension() == ".btrf") return (p.parent_path() / (p.stem().string() + ".map.pcd")).string();
  return model_path + ".map.pcd";
}

MapNormals computeMapNormals(const MapCloud& cloud, double radius_m) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  MapNormals out;
  pcl::Normal none;
  none.normal_x = none.normal_y = none.normal_z = none.curvature = nan;
  out.points.assign(cloud.size(), none);
  out.width = static_cast<uint32_t>(cloud.size());
  out.height = 1;
  out.is_dense = false;
  pcl::PointCloud<pcl::PointXYZ>::Ptr finite(new pcl::PointCloud<pcl::PointXYZ>);
  std::vector<size_t> index;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const pcl::PointXYZRGB& p = cloud[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    finite->push_back(pcl::PointXYZ(p.x, p.y, p.z));
    index.push_back(i);
  }
  if (finite->empty()) return out;
  pcl::NormalEstimationOMP<pcl::PointXYZ, pcl::Normal> estimation;  // all cores; the same normals as NormalEstimation
  estimation.setInputCloud(finite);
  estimation.setRadiusSearch(radius_m);
  MapNormals normals;
  estimation.compute(normals);
  for (size_t k = 0; k < index.size(); ++k) out[index[k]] = normals[k];
  return out;
}

void saveMapCloud(const std::string& path, const MapCloud& cloud) {
  saveMapCloud(path, cloud, computeMapNormals(cloud));
}

void saveMapCloud(const std::string& path, const MapCloud& cloud, const MapNormals& normals) {
  if (cloud.empty()) throw Error("map: no point to write to " + path);
  if (normals.size() != cloud.size())
    throw Error("map: " + std::to_string(normals.size()) + " normals for " + std::to_string(cloud.size()) +
                " points (" + path + ")");
  pcl::PointCloud<pcl::PointXYZRGBNormal> out;
  pcl::concatenateFields(cloud, normals, out);
  out.width = static_cast<uint32_t>(out.size());
  out.height = 1;
  const std::string partial = path + ".partial";
  if (pcl::io::savePCDFileBinary(partial, out) != 0) {
    std::remove(partial.c_str());
    throw Error("cannot write " + path);
  }
  if (std::rename(partial.c_str(), path.c_str()) != 0) {
    std::remove(partial.c_str());
    throw Error("cannot write " + path);
  }
}

MapCloud loadMapCloud(const std::string& path, MapNormals* normals) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error("no map file " + path);
  pcl::PCLPointCloud2 blob;
  pcl::PCDReader reader;
  {
    // The header first: PCL's read() crashes on a file whose header gives no points (e.g. any text file).
    pcl::PCLPointCloud2 header;
    Eigen::Vector4f origin;
    Eigen::Quaternionf orientation;
    int version = 0, data_type = 0;
    unsigned int data_index = 0;
    if (reader.readHeader(path, header, origin, orientation, version, data_type, data_index) != 0 ||
        header.fields.empty() || static_cast<uint64_t>(header.width) * header.height == 0)
      throw Error(path + ": not a readable PCD file (no PCD header with points)");
  }
  if (reader.read(path, blob) != 0) throw Error(path + ": not a readable PCD file");
  bool has_rgb = false, has_xyz = false;
  int xyz = 0, normal = 0;
  for (const pcl::PCLPointField& f : blob.fields) {
    if (f.name == "rgb" || f.name == "rgba") has_rgb = true;
    if (f.name == "x" || f.name == "y" || f.name == "z") ++xyz;
    if (f.name == "normal_x" || f.name == "normal_y" || f.name == "normal_z") ++normal;
  }
  has_xyz = xyz == 3;
  if (!has_xyz) throw Error(path + ": the PCD file has no x y z fields");
  MapCloud cloud;
  pcl::fromPCLPointCloud2(blob, cloud);
  if (!has_rgb)
    for (pcl::PointXYZRGB& p : cloud) p.r = p.g = p.b = 200;
  if (cloud.empty()) throw Error(path + ": the map holds no point");
  if (normals) {
    normals->clear();
    if (normal == 3) {
      pcl::fromPCLPointCloud2(blob, *normals);
      if (normals->size() != cloud.size()) normals->clear();
    }
  }
  return cloud;
}

}  // namespace btrf
