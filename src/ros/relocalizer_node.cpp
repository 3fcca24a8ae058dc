// relocalizer_node: btrf::ros::RelocalizerNodelet in a process of its own (same parameters, topics and
// services as the nodelet; the private namespace is the node's).
#include <nodelet/loader.h>
#include <ros/ros.h>
#include <boost/make_shared.hpp>

#include "btrf/ros/relocalizer_nodelet.h"
#include "btrf/util/allocator.h"

int main(int argc, char** argv) {
  btrf::configureAllocator();  // before any thread starts (btrf/util/allocator.h)
  ros::init(argc, argv, "relocalizer");
  // The class is linked in: no pluginlib look-up, so the node also runs without ROS_PACKAGE_PATH.
  const boost::function<boost::shared_ptr<nodelet::Nodelet>(const std::string&)> create = [](const std::string&) {
    return btrf::ros::makeRelocalizerNodelet();
  };
  nodelet::Loader loader(create);
  const nodelet::V_string args(argv + 1, argv + argc);
  if (!loader.load(ros::this_node::getName(), "btrf_relocalization/RelocalizerNodelet", ros::names::getRemappings(),
                   args))
    return 1;
  ros::spin();
  return 0;
}
