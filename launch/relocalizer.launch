<!--
  The relocalizer beside a camera driver (and a SLAM stack):
    roslaunch btrf_relocalization relocalizer.launch model:=/path/scene.btrf camera:=/camera
  or with several models (rooms), each frame in the one that explains it:
    roslaunch btrf_relocalization relocalizer.launch models:=/path/kitchen.btrf,/path/office.btrf
  or, without a model, learning from the SLAM that runs beside it (map -> camera on tf):
    roslaunch btrf_relocalization relocalizer.launch learn:=true camera:=/camera
  Starts a nodelet manager of its own, or joins a running one with manager:=NAME (e.g. the camera driver's,
  for zero-copy images: camera:=/camera manager:=/camera/camera_nodelet_manager).
-->
<launch>
  <arg name="model" default="" doc="model file written by btrf_train (with learn: the structure, optional)"/>
  <arg name="models" default=""
       doc="several model files, comma-separated, in place of model: each frame is relocalized in the model that
            explains it, each model placed by MODEL.placement.yaml beside it (docs/ros.md, Several models)"/>
  <arg name="learn" default="false"
       doc="true: learn live from the SLAM pose on tf (map_frame -> the image's frame) and relocalize with what
            was learnt when it is missing (docs/learning.md); no model needed"/>
  <arg name="learn_structure" default="" doc="with learn: RGB-D model whose split nodes are refilled; empty: model,
            and with model empty too the first forest is trained from the first keyframes"/>
  <arg name="camera" default="/camera" doc="namespace of the RGB-D camera driver"/>
  <arg name="driver" default="openni2"
       doc="topic names of a driver under camera: openni2 (openni2_launch, freenect_launch, astra), realsense
            (realsense2_camera with align_depth:=true), azure_kinect (Azure_Kinect_ROS_Driver); the *_topic
            arguments override it"/>
  <arg name="rgb_topic" doc="colour image, relative to camera"
       default="$(eval {'openni2': 'rgb/image_rect_color', 'realsense': 'color/image_raw', 'azure_kinect': 'rgb/image_raw'}[arg('driver')])"/>
  <arg name="camera_info_topic" doc="colour camera_info, relative to camera"
       default="$(eval {'openni2': 'rgb/camera_info', 'realsense': 'color/camera_info', 'azure_kinect': 'rgb/camera_info'}[arg('driver')])"/>
  <arg name="depth_topic" doc="depth registered to the colour camera (16UC1 mm or 32FC1 m), relative to camera"
       default="$(eval {'openni2': 'depth_registered/image_raw', 'realsense': 'aligned_depth_to_color/image_raw', 'azure_kinect': 'depth_to_rgb/image_raw'}[arg('driver')])"/>
  <arg name="use_depth" default="true" doc="false: colour and camera_info only (an RGB model)"/>
  <arg name="publish_tf" default="true" doc="publish map -> odom (or map -> camera)"/>
  <arg name="lazy_subscribe" default="true"
       doc="subscribe to the cameras only while needed (on_demand: a pending relocalization; continuous: tf or an output subscribed)"/>
  <arg name="image_transport" default="raw" doc="transport of the colour image (raw, compressed, ...)"/>
  <arg name="rviz" default="false" doc="true: start RViz with config/relocalizer.rviz"/>
  <arg name="map_frame" default="map"/>
  <arg name="odom_frame" default="odom"
       doc="none (or empty in an include): publish map -> camera directly; roslaunch drops an empty value given on
            the command line (odom_frame:= leaves odom), so say odom_frame:=none there"/>
  <arg name="base_frame" default="" doc="report this frame's pose instead of the camera's"/>
  <arg name="map_from_model" default="[0, 0, 0, 0, 0, 0, 1]"
       doc="x y z qx qy qz qw of the model's world frame in map_frame, as a YAML list"/>
  <arg name="mode" default="continuous" doc="continuous | on_demand"/>
  <arg name="tracking_lost_topic" default="tracking_lost"
       doc="std_msgs/Bool: true triggers a relocalization in on_demand mode"/>
  <arg name="manager" default="" doc="existing nodelet manager to join; empty: start one"/>
  <arg name="name" default="relocalizer"/>
  <arg name="config" default="$(find btrf_relocalization)/config/relocalizer.yaml"/>

  <!-- Relative paths are taken from the directory roslaunch runs in (the nodelet runs in ROS_HOME). -->
  <arg name="model_path" doc="(derived) model relative to the directory roslaunch was started in"
       value="$(eval ','.join(map(lambda p, d=optenv('PWD', '.'): p if p[:1] in ('/', '') else d + '/' + p, (arg('models') or arg('model')).split(','))))"/>
  <arg name="learn_structure_path" doc="(derived) learn_structure relative to the directory roslaunch was started in"
       value="$(eval arg('learn_structure') if arg('learn_structure')[:1] in ('/', '') else optenv('PWD', '.') + '/' + arg('learn_structure'))"/>
  <arg name="own_manager" value="$(eval arg('manager') == '')"/>
  <arg name="manager_name" value="$(arg name)_manager" if="$(arg own_manager)"/>
  <arg name="manager_name" value="$(arg manager)" unless="$(arg own_manager)"/>

  <!-- OpenMP threads sleep at barriers instead of spinning: beside other busy processes (a SLAM stack),
       spinning barriers slow RANSAC down up to 10x. Applies to the manager started here. -->
  <node if="$(arg own_manager)" pkg="nodelet" type="nodelet" name="$(arg name)_manager" args="manager"
        output="screen">
    <env name="OMP_WAIT_POLICY" value="PASSIVE"/>
  </node>

  <node pkg="nodelet" type="nodelet" name="$(arg name)" output="screen"
        args="load btrf_relocalization/RelocalizerNodelet $(arg manager_name)">
    <rosparam command="load" file="$(arg config)"/>
    <!-- model, learn_structure: an empty argument leaves the config's value (one set in config:=FILE stays) -->
    <param if="$(eval arg('model_path') != '')" name="model" value="$(arg model_path)"/>
    <param name="learn" value="$(arg learn)"/>
    <param if="$(eval arg('learn_structure_path') != '')" name="learn_structure" value="$(arg learn_structure_path)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="map_frame" value="$(arg map_frame)"/>
    <param name="odom_frame" value="$(eval '' if arg('odom_frame') == 'none' else arg('odom_frame'))"/>
    <param name="base_frame" value="$(arg base_frame)"/>
    <rosparam param="map_from_model" subst_value="true">$(arg map_from_model)</rosparam>
    <param name="use_depth" value="$(arg use_depth)"/>
    <param name="publish_tf" value="$(arg publish_tf)"/>
    <param name="lazy_subscribe" value="$(arg lazy_subscribe)"/>
    <param name="image_transport" value="$(arg image_transport)"/>
    <remap from="rgb/image" to="$(arg camera)/$(arg rgb_topic)"/>
    <remap from="rgb/camera_info" to="$(arg camera)/$(arg camera_info_topic)"/>
    <remap from="depth/image" to="$(arg camera)/$(arg depth_topic)"/>
    <remap from="tracking_lost" to="$(arg tracking_lost_topic)"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="$(arg name)_rviz"
        args="-d $(find btrf_relocalization)/config/relocalizer.rviz"/>
</launch>
