<!-- Soak test of the relocalizer (scripts/soak.sh): the nodelet in a manager that roslaunch respawns (or the
     stand-alone relocalizer_node with nodelet:=false), the stream harness (camera, odometry, checks) and the
     service harness (~relocalize without pause, truncated models on ~load_model). See README, Reliability. -->
<launch>
  <arg name="model"/>
  <arg name="out"/>
  <arg name="duration" default="600"/>
  <arg name="restart_at" default="-1"/>
  <arg name="nodelet" default="true"/>
  <arg name="node_prefix" default=""/>
  <arg name="max_rss_growth_pct" default="10"/>

  <group if="$(arg nodelet)">
    <node pkg="nodelet" type="nodelet" name="soak_manager" args="manager" output="log" respawn="true"
          respawn_delay="1">
      <env name="OMP_WAIT_POLICY" value="PASSIVE"/>
    </node>
    <!-- With a bond (the default): when the manager dies, the loader exits, is respawned and loads the
         nodelet into the new manager. -->
    <node pkg="nodelet" type="nodelet" name="relocalizer" output="log" respawn="true" respawn_delay="1"
          args="load btrf_relocalization/RelocalizerNodelet soak_manager">
      <param name="model" value="$(arg model)"/>
      <param name="odom_frame" value="odom"/>
      <param name="max_odom_gap" value="0.05"/>  <!-- odometry at 30 Hz: samples 33 ms apart -->
      <remap from="rgb/image" to="/camera/rgb/image_raw"/>
      <remap from="rgb/camera_info" to="/camera/rgb/camera_info"/>
      <remap from="depth/image" to="/camera/depth_registered/image_raw"/>
    </node>
  </group>
  <group unless="$(arg nodelet)">
    <node pkg="btrf_relocalization" type="relocalizer_node" name="relocalizer" output="log"
          launch-prefix="$(arg node_prefix)">
      <env name="OMP_WAIT_POLICY" value="PASSIVE"/>
      <param name="model" value="$(arg model)"/>
      <param name="odom_frame" value="odom"/>
      <param name="max_odom_gap" value="0.05"/>  <!-- odometry at 30 Hz: samples 33 ms apart -->
      <remap from="rgb/image" to="/camera/rgb/image_raw"/>
      <remap from="rgb/camera_info" to="/camera/rgb/camera_info"/>
      <remap from="depth/image" to="/camera/depth_registered/image_raw"/>
    </node>
  </group>

  <node pkg="btrf_relocalization" type="btrf_soak_harness" name="soak_stream" output="screen" required="true">
    <param name="role" value="stream"/>
    <param name="duration_s" value="$(arg duration)"/>
    <param name="restart_at_s" value="$(arg restart_at)"/>
    <param name="process" value="__name:=soak_manager" if="$(arg nodelet)"/>
    <param name="process" value="__name:=relocalizer" unless="$(arg nodelet)"/>
    <param name="max_rss_growth_pct" value="$(arg max_rss_growth_pct)"/>
    <param name="summary" value="$(arg out)/soak_stream.json"/>
  </node>
  <node pkg="btrf_relocalization" type="btrf_soak_harness" name="soak_service" output="screen">
    <param name="role" value="service"/>
    <param name="duration_s" value="$(arg duration)"/>
    <param name="model" value="$(arg model)"/>
    <param name="scratch" value="$(arg out)"/>
    <param name="summary" value="$(arg out)/soak_service.json"/>
  </node>
</launch>
