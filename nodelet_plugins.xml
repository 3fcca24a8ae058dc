<library path="lib/libbtrf_ros">
  <class name="btrf_relocalization/RelocalizerNodelet" type="btrf::ros::RelocalizerNodelet"
         base_class_type="nodelet::Nodelet">
    <description>
      Camera relocalization from RGB-D frames with a backtracking regression forest: subscribes to
      rgb/image, rgb/camera_info and depth/image, publishes ~pose, ~result, ~inliers and tf, serves ~relocalize and
      ~load_model.
    </description>
  </class>
</library>
