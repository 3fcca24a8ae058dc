// PosePublisher::publishMap: the model's map cloud (btrf/map/map_cloud.h) on ~map_cloud, through
// pcl_conversions (its own translation unit: PCL's headers are heavy).
#include <pcl_conversions/pcl_conversions.h>
#include <sensor_msgs/PointCloud2.h>

#include "btrf/map/map_cloud.h"
#include "btrf/pipeline/model_loader.h"
#include "pose_publisher.h"

namespace btrf {
namespace ros {

std::string PosePublisher::publishMap(const std::string& model_path) {
  // Several models ("a.btrf,b.btrf"): every map, each moved by its placement (pipeline/model_loader.h).
  const std::vector<std::string> models = splitModelList(model_path);
  MapCloud cloud;
  std::string line;
  try {
    for (const std::string& model : models) {
      const std::string path = mapPathFor(model);
      MapCloud one = loadMapCloud(path);
      Eigen::Affine3f m = Eigen::Affine3f::Identity();  // one model: as it is (openModels places sets only)
      if (models.size() > 1) m = Eigen::Affine3f(placementOf(model).matrix().cast<float>());
      if (!model_is_map_) m = map_from_model_.cast<float>() * m;
      for (pcl::PointXYZRGB& p : one) p.getVector3fMap() = m * p.getVector3fMap();
      cloud += one;
      line += (line.empty() ? "" : ", ") + std::to_string(one.size()) + " points from " + path;
    }
    line = "~map_cloud: " + line;
  } catch (const std::exception& e) {
    cloud.clear();
    line = "~map_cloud empty: " + std::string(e.what());
  }
  send(&cloud);
  return line;
}

std::string PosePublisher::publishMap(const MapCloud& model_cloud, const std::string& what) {
  MapCloud cloud = model_cloud;
  if (!model_is_map_) {
    const Eigen::Affine3f m(map_from_model_.cast<float>());
    for (pcl::PointXYZRGB& p : cloud) p.getVector3fMap() = m * p.getVector3fMap();
  }
  send(&cloud);
  return "~map_cloud: " + std::to_string(cloud.size()) + " points of " + what;
}

void PosePublisher::send(MapCloud* cloud_ptr) {
  MapCloud& cloud = *cloud_ptr;
  cloud.width = static_cast<uint32_t>(cloud.size());
  cloud.height = 1;
  sensor_msgs::PointCloud2 msg;
  pcl::toROSMsg(cloud, msg);
  msg.header.frame_id = options_.map_frame;
  msg.header.stamp = ::ros::Time::now();
  map_pub_.publish(msg);
}

}  // namespace ros
}  // namespace btrf
