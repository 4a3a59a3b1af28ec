<?xml version="1.0"?>
<!-- dualgrasp on a Baxter (real, or launch/mock_baxter.launch profile:=real_robot + the simulated
     world for the camera): the preflight (launch/preflight.launch: version, e-stop, enable, camera
     opened at the configured mode, grippers calibrated and configured, tf and tool frames; a
     failure stops this launch, its checklist says why), perception with the hand detector
     (launch/perception.launch: markers, depth, targets, Eq. 11 selection) and the main and
     auxiliary arm controllers (launch/controllers.launch), which wait for the preflight's pass and
     for the robot to be enabled, saying so periodically, before they touch the robot;
     rviz:=true opens config/dualgrasp.rviz.
     Args: camera, config, mode, markers, depth_model, n_frames, camera_calibration (passed to
     perception.launch; config, mode and camera_calibration to controllers.launch too, which plans the
     left arm with the joint offsets of the camera calibration perception uses), hands (true: the hand detector), preflight (true), enable (false: the
     preflight enables the robot when true), preflight_config (config/preflight.yaml: camera mode, exposure, gain, rates),
     gripper_config (config/gripper.yaml: configure values, finger geometry, tool offsets; for the
     preflight and the controllers), controllers (true), grasp_config (config/grasp.yaml),
     sync_mode (stamp|delay), ik (local|service), control_nice (the controllers' niceness, 0;
     negative puts their streaming loops ahead of perception when the CPU is short, needs root),
     verify (true|false: the position verification before the descent, improved mode only; '' =
     grasp.yaml's verify/enabled), arm_alignment (calibrate_arm_alignment's file: both controllers plan
     the right arm as the left hand camera sees it; '' = grasp.yaml's controller/arm_alignment_file),
     rviz (false).
     Run it against the robot's master (ROS_MASTER_URI=http://<robot>:11311, ROS_IP set), without
     robot_description.launch (the robot publishes its own URDF and tf). -->
<launch>
  <arg name="camera" default="/cameras/left_hand_camera"/>
  <arg name="config" default="$(find dualgrasp)/config/perception.yaml"/>
  <arg name="mode" default=""/>
  <arg name="markers" default="$(find dualgrasp)/config/markers.yaml"/>
  <!-- '' = perception.yaml's depth/model_file (the shipped config/depth_model.yaml) -->
  <arg name="depth_model" default=""/>
  <arg name="n_frames" default=""/>
  <arg name="camera_calibration" default=""/>
  <arg name="hands" default="true"/>
  <arg name="preflight" default="true"/>
  <arg name="enable" default="false"/>
  <arg name="preflight_config" default="$(find dualgrasp)/config/preflight.yaml"/>
  <arg name="gripper_config" default="$(find dualgrasp)/config/gripper.yaml"/>
  <arg name="controllers" default="true"/>
  <arg name="grasp_config" default="$(find dualgrasp)/config/grasp.yaml"/>
  <arg name="sync_mode" default="stamp"/>
  <arg name="ik" default="local"/>
  <arg name="control_nice" default="0"/>
  <arg name="verify" default=""/>
  <arg name="arm_alignment" default=""/>
  <arg name="rviz" default="false"/>

  <include if="$(arg preflight)" file="$(find dualgrasp)/launch/preflight.launch">
    <arg name="enable" value="$(arg enable)"/>
    <arg name="config" value="$(arg preflight_config)"/>
    <arg name="gripper_config" value="$(arg gripper_config)"/>
    <arg name="stay" value="true"/>
  </include>

  <include file="$(find dualgrasp)/launch/perception.launch">
    <arg name="camera" value="$(arg camera)"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="markers" value="$(arg markers)"/>
    <arg name="depth_model" value="$(arg depth_model)"/>
    <arg name="n_frames" value="$(arg n_frames)"/>
    <arg name="camera_calibration" value="$(arg camera_calibration)"/>
    <arg name="hands" value="$(arg hands)"/>
  </include>

  <include if="$(arg controllers)" file="$(find dualgrasp)/launch/controllers.launch">
    <arg name="config" value="$(arg grasp_config)"/>
    <arg name="gripper_config" value="$(arg gripper_config)"/>
    <arg name="sync_mode" value="$(arg sync_mode)"/>
    <arg name="ik" value="$(arg ik)"/>
    <arg name="wait_for_preflight" value="$(arg preflight)"/>
    <arg name="nice" value="$(arg control_nice)"/>
    <arg name="verify" value="$(arg verify)"/>
    <arg name="arm_alignment" value="$(arg arm_alignment)"/>
    <arg name="perception_config" value="$(arg config)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="camera_calibration" value="$(arg camera_calibration)"/>
  </include>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find dualgrasp)/config/dualgrasp.rviz"/>
</launch>
