// PosePublisher::publishMap: the model's map cloud (btrf/map/map_cloud.h) on ~map_cloud, through
// pcl_conversions (its own translation unit: PCL's headers are heavy).
#include <pcl_conversions/pcl_conversions.h>
#include <sensor_msgs/PointCloud2.h>

#include "btrf/map/map_cloud.h"
#include "pose_publisher.h"

namespace btrf {
namespace ros {

std::string PosePublisher::publishMap(const std::string& model_path) {
  const std::string path = mapPathFor(model_path);
  MapCloud cloud;
  std::string line;
  try {
    cloud = loadMapCloud(path);
    if (!model_is_map_) {
      const Eigen::Affine3f m = map_from_model_.cast<float>();
      for (pcl::PointXYZRGB& p : cloud) p.getVector3fMap() = m * p.getVector3fMap();
    }
    line = "~map_cloud: " + std::to_string(cloud.size()) + " points from " + path;
  } catch (const std::exception& e) {
    cloud.clear();
    line = "~map_cloud empty: " + std::string(e.what());
  }
  cloud.width = static_cast<uint32_t>(cloud.size());
  cloud.height = 1;
  sensor_msgs::PointCloud2 msg;
  pcl::toROSMsg(cloud, msg);
  msg.header.frame_id = options_.map_frame;
  msg.header.stamp = ::ros::Time::now();
  map_pub_.publish(msg);
  return line;
}

}  // namespace ros
}  // namespace btrf
