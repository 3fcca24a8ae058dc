<!--
  Accuracy and latency of the relocalizer on a bag written by btrf_dataset_to_bag (or any bag with the camera
  topics and the ground truth as tf map_gt -> camera_gt):
    roslaunch btrf_relocalization evaluate_bag.launch model:=scene.btrf bag:=scene.bag result_json:=result.json
  Plays the bag on simulated time (rosbag play publishes /clock; playback starts after `delay` seconds, for
  the model to load), runs the relocalizer nodelet in continuous mode (map -> camera, no odometry, no tf
  published: the ground truth map_gt -> camera_gt never meets the relocalizer's frames), and btrf_evaluate_bag
  in live mode, which matches every ~result to the ground truth read from the bag at the same stamp, writes
  result_json (and result_csv, plot when given) after the last frame, and ends the launch. record:=FILE also records the results and /tf for
  btrf_evaluate_bag on FILE later (offline mode).
  Any other recording (a driver + SLAM or motion-capture bag): gt_image_topic:=/camera/rgb/image_rect_color with
  gt_parent:= and gt_child:= (a tf pair of the bag, interpolated at each image stamp) or tum:=groundtruth.txt.
-->
<launch>
  <arg name="model" doc="model file written by btrf_train"/>
  <arg name="bag" doc="bag to play (btrf_dataset_to_bag)"/>
  <arg name="result_json" doc="summary written by btrf_evaluate_bag"/>
  <arg name="result_csv" default="" doc="per-frame CSV; empty: none"/>
  <arg name="plot" default="" doc="PNG: trajectory (FILE.png) and error over time (FILE_error.png); empty: none"/>
  <arg name="record" default="" doc="also record the results and /tf into this bag; empty: no recording"/>
  <arg name="rate" default="1.0" doc="rosbag play rate factor (1: the bag's own frame rate)"/>
  <arg name="delay" default="3" doc="seconds between start-up and playback (model loading)"/>
  <arg name="camera" default="/camera"/>
  <arg name="config" default="$(find btrf_relocalization)/config/relocalizer.yaml"/>
  <arg name="idle_timeout" default="3" doc="seconds without a result after the last frame before finishing"/>
  <arg name="gt_parent" default="map_gt" doc="ground-truth parent frame on the bag's tf"/>
  <arg name="gt_child" default="camera_gt" doc="ground-truth camera frame on the bag's tf"/>
  <arg name="gt_image_topic" default=""
       doc="the frames are the images on this topic, the ground truth interpolated at each stamp; empty: the
            tf samples gt_parent -> gt_child are the frames (btrf_dataset_to_bag)"/>
  <arg name="tum" default="" doc="ground truth from this TUM groundtruth.txt instead of tf (needs gt_image_topic)"/>
  <arg name="required" default="true" doc="end the launch when the evaluation is written"/>

  <param name="/use_sim_time" value="true"/>

  <node pkg="nodelet" type="nodelet" name="relocalizer_manager" args="manager" output="screen">
    <env name="OMP_WAIT_POLICY" value="PASSIVE"/>
  </node>
  <node pkg="nodelet" type="nodelet" name="relocalizer" output="screen"
        args="load btrf_relocalization/RelocalizerNodelet relocalizer_manager --no-bond">
    <rosparam command="load" file="$(arg config)"/>
    <param name="model" value="$(arg model)"/>
    <param name="mode" value="continuous"/>
    <param name="odom_frame" value=""/>
    <param name="publish_tf" value="false"/>
    <remap from="rgb/image" to="$(arg camera)/rgb/image_rect_color"/>
    <remap from="rgb/camera_info" to="$(arg camera)/rgb/camera_info"/>
    <remap from="depth/image" to="$(arg camera)/depth_registered/image_raw"/>
  </node>

  <node pkg="rosbag" type="play" name="play" args="--clock --hz=1000 -q -d $(arg delay) -r $(arg rate) $(arg bag)"/>
  <node if="$(eval arg('record') != '')" pkg="rosbag" type="record" name="record"
        args="-O $(arg record) /relocalizer/result /tf"/>

  <node pkg="btrf_relocalization" type="btrf_evaluate_bag" name="evaluate_bag" output="screen"
        required="$(arg required)"
        args="$(eval '--live --ground-truth ' + arg('bag') + ' --json ' + arg('result_json')
              + ' --idle-timeout ' + str(arg('idle_timeout'))
              + ' --gt-parent ' + arg('gt_parent') + ' --gt-child ' + arg('gt_child')
              + ((' --gt-image-topic ' + arg('gt_image_topic')) if arg('gt_image_topic') else '')
              + ((' --tum ' + arg('tum')) if arg('tum') else '')
              + ((' --csv ' + arg('result_csv')) if arg('result_csv') else '')
              + ((' --plot ' + arg('plot')) if arg('plot') else ''))"/>
</launch>
