<?xml version="1.0"?>
<package format="3">
  <name>btrf_relocalization</name>
  <version>0.1.0</version>
  <description>
    Camera relocalization from a single RGB-D frame with backtracking regression forests
    (Meng et al., IROS 2017): a ROS-free core library, command-line tools to train and evaluate,
    and a ROS nodelet.
  </description>
  <maintainer email="btrf@example.org">btrf_relocalization developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <depend>eigen</depend>
  <depend>libopencv-dev</depend>
  <depend>roscpp</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <depend>message_filters</depend>
  <depend>image_transport</depend>
  <depend>cv_bridge</depend>
  <depend>image_geometry</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_msgs</depend>
  <depend>diagnostic_updater</depend>
  <depend>dynamic_reconfigure</depend>
  <depend>diagnostic_msgs</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>rosbag</depend>
  <!-- the map cloud: pcl::VoxelGrid, PCD files (btrf_map) and ~map_cloud (Debian libpcl-dev,
       libpcl-conversions-dev) -->
  <depend>libpcl-all-dev</depend>
  <depend>pcl_conversions</depend>
  <!-- the map refinement's nearest map points (Debian libnanoflann-dev, header only) -->
  <build_depend>libnanoflann-dev</build_depend>
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>

  <test_depend>gtest</test_depend>
  <test_depend>rostest</test_depend>
  <!-- hardening: libFuzzer targets, ThreadSanitizer with libomp (README, Reliability) -->
  <test_depend>clang</test_depend>
  <test_depend>libomp-dev</test_depend>

  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
