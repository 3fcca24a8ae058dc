<!--
  The relocalizer beside a SLAM (or visual odometry) stack, REP-105 style: the SLAM stack publishes
  odom_frame -> ... -> camera, the relocalizer publishes map_frame -> odom_frame when asked:
    roslaunch btrf_relocalization with_slam_example.launch model:=scene.btrf camera:=/camera \
        odom_frame:=odom base_frame:=base_link tracking_lost_topic:=/slam/tracking_lost
  The SLAM stack must not publish map_frame -> odom_frame itself (a frame has one parent); if it does, give
  the relocalizer publish_tf:=false and feed /relocalizer/pose to the SLAM stack's relocalization input.
  Start your SLAM stack beside this file (or include this file in your SLAM launch file).
-->
<launch>
  <arg name="model" doc="model file written by btrf_train, trained in the map frame"/>
  <arg name="camera" default="/camera" doc="namespace of the RGB-D camera driver"/>
  <arg name="rgb_topic" default="rgb/image_rect_color"/>
  <arg name="camera_info_topic" default="rgb/camera_info"/>
  <arg name="depth_topic" default="depth_registered/image_raw"/>
  <arg name="map_frame" default="map"/>
  <arg name="odom_frame" default="odom" doc="root of the SLAM stack's tf tree"/>
  <arg name="base_frame" default="base_link" doc="frame whose pose ~pose reports"/>
  <arg name="map_from_model" default="[0, 0, 0, 0, 0, 0, 1]"
       doc="x y z qx qy qz qw of the model's world frame in map_frame (docs/ros.md, placing the model)"/>
  <arg name="tracking_lost_topic" default="/slam/tracking_lost"
       doc="std_msgs/Bool from the SLAM stack (or an adapter): true when it loses tracking"/>
  <arg name="mode" default="on_demand" doc="on_demand: relocalize only when tracking is lost or asked"/>
  <arg name="publish_tf" default="true"/>
  <arg name="manager" default="" doc="nodelet manager to join (e.g. the camera driver's); empty: own one"/>

  <include file="$(find btrf_relocalization)/launch/relocalizer.launch">
    <arg name="model" value="$(arg model)"/>
    <arg name="camera" value="$(arg camera)"/>
    <arg name="rgb_topic" value="$(arg rgb_topic)"/>
    <arg name="camera_info_topic" value="$(arg camera_info_topic)"/>
    <arg name="depth_topic" value="$(arg depth_topic)"/>
    <arg name="map_frame" value="$(arg map_frame)"/>
    <arg name="odom_frame" value="$(arg odom_frame)"/>
    <arg name="base_frame" value="$(arg base_frame)"/>
    <arg name="map_from_model" value="$(arg map_from_model)"/>
    <arg name="tracking_lost_topic" value="$(arg tracking_lost_topic)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="manager" value="$(arg manager)"/>
    <arg name="publish_tf" value="$(arg publish_tf)"/>
  </include>
</launch>
