#pragma once
// btrf_relocalization/RelocalizerNodelet: the ROS wrapper of the relocalizer pipelines (docs/ros.md). The class
// is declared in src/ros/relocalizer_nodelet.cpp; relocalizer_node makes one through this factory.
#include <boost/shared_ptr.hpp>
#include <nodelet/nodelet.h>

namespace btrf {
namespace ros {

boost::shared_ptr<nodelet::Nodelet> makeRelocalizerNodelet();

}  // namespace ros
}  // namespace btrf
