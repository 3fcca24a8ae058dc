<!--
  Accuracy and latency of the relocalizer on a bag written by btrf_dataset_to_bag (or any bag with the camera
  topics and the ground truth as tf map_gt -> camera_gt):
    roslaunch btrf_relocalization evaluate_bag.launch model:=scene.btrf bag:=scene.bag result_json:=result.json
  Plays the bag on simulated time (rosbag play publishes /clock) as soon as the relocalizer says it is ready
  (its latched ~ready: model loaded, cameras subscribed; play_when_ready waits up to ready_timeout), runs the relocalizer nodelet in continuous mode (map -> camera, no odometry, no tf
  published: the ground truth map_gt -> camera_gt never meets the relocalizer's frames), and btrf_evaluate_bag
  in live mode, which matches every ~result to the ground truth read from the bag at the same stamp, writes
  result_json (and result_csv, plot when given) after the last frame, and ends the launch. record:=FILE also records the results and /tf for
  btrf_evaluate_bag on FILE later (offline mode).
  Learning live instead of a model (docs/learning.md): learn:=true, the bag's SLAM pose map -> camera on tf over
  part of it (slam_parent, slam_child); the relocalizer learns while it is there and relocalizes the rest:
    roslaunch btrf_relocalization evaluate_bag.launch learn:=true bag:=slam.bag result_json:=result.json
  Any other recording (a driver + SLAM or motion-capture bag): gt_image_topic:=/camera/rgb/image_rect_color with
  gt_parent:= and gt_child:= (a tf pair of the bag, interpolated at each image stamp) or tum:=groundtruth.txt.
-->
<launch>
  <arg name="model" default="" doc="model file written by btrf_train (with learn: the structure, optional)"/>
  <arg name="learn" default="false"
       doc="true: the relocalizer learns live while the bag's SLAM pose (slam_parent -> slam_child on tf) is there
            and relocalizes the rest; no model needed. The lost frames are summarized apart"/>
  <arg name="learn_structure" default="" doc="with learn: RGB-D model whose split nodes are refilled; empty: model,
            and with model empty too the first forest is trained from the first keyframes"/>
  <arg name="slam_parent" default="$(eval 'map' if arg('learn') else '')"
       doc="the SLAM's map frame on the bag's tf (learn: the relocalizer's map_frame); with slam_child, the frames
            without a SLAM pose are also summarized apart (frames_lost, pct_5cm_5deg_lost, ...); empty: not"/>
  <arg name="slam_child" default="$(eval 'camera_rgb_optical_frame' if arg('learn') else '')"
       doc="the camera frame of the SLAM pose (the colour image's frame_id)"/>
  <arg name="bag" doc="bag to play (btrf_dataset_to_bag)"/>
  <arg name="result_json" doc="summary written by btrf_evaluate_bag"/>
  <arg name="result_csv" default="" doc="per-frame CSV; empty: none"/>
  <arg name="plot" default="" doc="PNG: trajectory (FILE.png) and error over time (FILE_error.png); empty: none"/>
  <arg name="record" default="" doc="also record the results and /tf into this bag; empty: no recording"/>
  <arg name="rate" default="1.0" doc="rosbag play rate factor (1: the bag's own frame rate)"/>
  <arg name="delay" default="1"
       doc="seconds between rosbag play advertising the topics and playing (the subscribers connect meanwhile)"/>
  <arg name="ready_timeout" default="120"
       doc="seconds to wait for the relocalizer's ~ready before failing (the bag is then not played)"/>
  <arg name="startup_delay" default="0"
       doc="(tests) seconds the relocalizer waits before loading its model: the bag must still be played whole"/>
  <arg name="min_results" default="0.5"
       doc="btrf_evaluate_bag exits 1 when fewer than this share of the frames got a result"/>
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

  <!-- Relative paths are taken from the directory roslaunch runs in (the nodes run in ROS_HOME). -->
  <arg name="model_path" doc="(derived) model relative to the directory roslaunch was started in"
       value="$(eval arg('model') if arg('model')[:1] in ('/', '') else optenv('PWD', '.') + '/' + arg('model'))"/>
  <arg name="learn_structure_path" doc="(derived) learn_structure relative to the directory roslaunch was started in"
       value="$(eval arg('learn_structure') if arg('learn_structure')[:1] in ('/', '') else optenv('PWD', '.') + '/' + arg('learn_structure'))"/>
  <arg name="bag_path" doc="(derived) bag relative to the directory roslaunch was started in"
       value="$(eval arg('bag') if arg('bag')[:1] in ('/', '') else optenv('PWD', '.') + '/' + arg('bag'))"/>
  <arg name="result_json_path" doc="(derived) result_json relative to the directory roslaunch was started in"
       value="$(eval arg('result_json') if arg('result_json')[:1] in ('/', '') else optenv('PWD', '.') + '/' + arg('result_json'))"/>
  <arg name="result_csv_path" doc="(derived) result_csv relative to the directory roslaunch was started in"
       value="$(eval arg('result_csv') if arg('result_csv')[:1] in ('/', '') else optenv('PWD', '.') + '/' + arg('result_csv'))"/>
  <arg name="plot_path" doc="(derived) plot relative to the directory roslaunch was started in"
       value="$(eval arg('plot') if arg('plot')[:1] in ('/', '') else optenv('PWD', '.') + '/' + arg('plot'))"/>
  <arg name="record_path" doc="(derived) record relative to the directory roslaunch was started in"
       value="$(eval arg('record') if arg('record')[:1] in ('/', '') else optenv('PWD', '.') + '/' + arg('record'))"/>
  <arg name="tum_path" doc="(derived) tum relative to the directory roslaunch was started in"
       value="$(eval arg('tum') if arg('tum')[:1] in ('/', '') else optenv('PWD', '.') + '/' + arg('tum'))"/>

  <param name="/use_sim_time" value="true"/>

  <node pkg="nodelet" type="nodelet" name="relocalizer_manager" args="manager" output="screen">
    <env name="OMP_WAIT_POLICY" value="PASSIVE"/>
  </node>
  <node pkg="nodelet" type="nodelet" name="relocalizer" output="screen"
        args="load btrf_relocalization/RelocalizerNodelet relocalizer_manager --no-bond">
    <rosparam command="load" file="$(arg config)"/>
    <!-- model, learn_structure: an empty argument leaves the config's value (one set in config:=FILE stays) -->
    <param if="$(eval arg('model_path') != '')" name="model" value="$(arg model_path)"/>
    <param name="learn" value="$(arg learn)"/>
    <param if="$(eval arg('learn_structure_path') != '')" name="learn_structure" value="$(arg learn_structure_path)"/>
    <param if="$(eval arg('slam_parent') != '')" name="map_frame" value="$(arg slam_parent)"/>
    <param name="mode" value="continuous"/>
    <param name="startup_delay" value="$(arg startup_delay)"/>
    <param name="odom_frame" value=""/>
    <param name="publish_tf" value="false"/>
    <!-- every frame of the bag from its first: subscribed from the start, not when the evaluator subscribes -->
    <param name="lazy_subscribe" value="false"/>
    <remap from="rgb/image" to="$(arg camera)/rgb/image_rect_color"/>
    <remap from="rgb/camera_info" to="$(arg camera)/rgb/camera_info"/>
    <remap from="depth/image" to="$(arg camera)/depth_registered/image_raw"/>
  </node>

  <node pkg="btrf_relocalization" type="play_when_ready" name="play" output="screen"
        args="--ready-topic /relocalizer/ready --timeout $(arg ready_timeout) -- --clock --hz=1000 -q -d $(arg delay) -r $(arg rate) $(arg bag_path)"/>
  <node if="$(eval arg('record') != '')" pkg="rosbag" type="record" name="record"
        args="-O $(arg record_path) /relocalizer/result /tf"/>

  <node pkg="btrf_relocalization" type="btrf_evaluate_bag" name="evaluate_bag" output="screen"
        required="$(arg required)"
        args="$(eval '--live --ground-truth ' + arg('bag_path') + ' --json ' + arg('result_json_path')
              + ' --idle-timeout ' + str(arg('idle_timeout'))
              + ' --ready-topic /relocalizer/ready --ready-timeout ' + str(arg('ready_timeout'))
              + ' --min-results ' + str(arg('min_results'))
              + ' --gt-parent ' + arg('gt_parent') + ' --gt-child ' + arg('gt_child')
              + ((' --gt-image-topic ' + arg('gt_image_topic')) if arg('gt_image_topic') else '')
              + ((' --tum ' + arg('tum_path')) if arg('tum') else '')
              + ((' --slam-parent ' + arg('slam_parent') + ' --slam-child ' + arg('slam_child'))
                 if arg('slam_parent') else '')
              + ((' --csv ' + arg('result_csv_path')) if arg('result_csv') else '')
              + ((' --plot ' + arg('plot_path')) if arg('plot') else ''))"/>
</launch>
