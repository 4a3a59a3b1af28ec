<?xml version="1.0"?>
<!-- Perception of paper sections 3.1-3.3: marker_detector (hand camera -> /dualgrasp/markers,
     /dualgrasp/debug_image) and target_localizer (Eq. 1-3 depth acquisition, Eq. 2, Eq. 4-10,
     pairing -> latched /dualgrasp/targets, /dualgrasp/visualization, service
     /dualgrasp/acquire_depth).
     Args: camera (topic namespace of the hand camera), config (perception.yaml: localizer
     parameters), mode (paper | improved | raw; empty = the config file's), markers (markers.yaml:
     detector parameters, per-id sizes, objects), depth_model (Eq. 2 model file; empty = the config
     file's depth/model_file), n_frames (Eq. 1 threshold; empty = the config file's depth/n_frames),
     base_frame and tf_timeout (empty = the localizer's own defaults), camera_calibration (a camera
     calibration file, calibrate_hand_camera's, that marker_detector uses instead of camera_info's K, D
     and target_localizer for the camera's pose on the hand instead of the URDF's, in the improved
     mode; empty = the config file's camera_calibration_file), hands (false; true:
     also the hand detector, scripts/hand_detector_node with config/hands.yaml, for the Eq. 11
     selection: it exits with a message if its backend is not installed (make setup-hands), which
     does not stop the rest).
     The config files are laid over the shipped ones by the nodes (what they do not set keeps
     its shipped value); an unknown key stops the node with its name. -->
<launch>
  <arg name="camera" default="/cameras/left_hand_camera"/>
  <arg name="config" default="$(find dualgrasp)/config/perception.yaml"/>
  <arg name="mode" default=""/>
  <arg name="markers" default="$(find dualgrasp)/config/markers.yaml"/>
  <arg name="depth_model" default=""/>
  <arg name="n_frames" default=""/>
  <arg name="base_frame" default=""/>
  <arg name="tf_timeout" default=""/>
  <arg name="camera_calibration" default=""/>
  <arg name="hands" default="false"/>

  <node pkg="dualgrasp" type="marker_detector_node" name="marker_detector" output="screen">
    <rosparam command="load" file="$(arg markers)"/>
    <rosparam command="load" file="$(arg config)" ns="perception"/>
    <param if="$(eval arg('mode') != '')" name="perception/mode" value="$(arg mode)"/>
    <param if="$(eval arg('camera_calibration') != '')" name="perception/camera_calibration_file"
           value="$(arg camera_calibration)"/>
    <remap from="image" to="$(arg camera)/image"/>
    <remap from="camera_info" to="$(arg camera)/camera_info"/>
  </node>

  <node pkg="dualgrasp" type="target_localizer_node" name="target_localizer" output="screen">
    <rosparam command="load" file="$(arg config)"/>
    <rosparam command="load" file="$(arg markers)" ns="markers"/>
    <param if="$(eval arg('mode') != '')" name="mode" value="$(arg mode)"/>
    <param if="$(eval arg('n_frames') != '')" name="depth/n_frames" value="$(arg n_frames)" type="int"/>
    <param if="$(eval arg('depth_model') != '')" name="depth_model_file" value="$(arg depth_model)"/>
    <param if="$(eval arg('base_frame') != '')" name="base_frame" value="$(arg base_frame)"/>
    <param if="$(eval arg('tf_timeout') != '')" name="tf_timeout" value="$(arg tf_timeout)" type="double"/>
    <!-- the same file gives the localizer the camera's calibrated pose on the hand (improved mode) -->
    <param if="$(eval arg('camera_calibration') != '')" name="camera_calibration_file"
           value="$(arg camera_calibration)"/>
  </node>

  <node if="$(arg hands)" pkg="dualgrasp" type="hand_detector_node" name="hand_detector" output="screen">
    <rosparam command="load" file="$(find dualgrasp)/config/hands.yaml"/>
  </node>
</launch>
