<?xml version="1.0"?>
<!-- Main and auxiliary arm controllers (paper section 3.3), parameters from config/grasp.yaml.
     Args: config (parameter file), gripper_config (config/gripper.yaml: configure values, finger
     geometry, tool offsets; loaded into ~gripper of both), sync_mode (stamp | delay; '' = the
     config's controller/sync_mode), ik (local | service; '' = the config's controller/ik), nice (the
     controllers' niceness, default 0; negative = ahead of perception when the CPU is short: each
     arm streams its trajectory on its own, so a starved loop shifts one arm against the other;
     negative values need root or CAP_SYS_NICE, else `nice` warns and runs them at 0), respawn
     (restart a controller that died, default false: the fault rostests kill them),
     wait_for_preflight (false; true: both wait for the preflight's pass on dualgrasp/preflight before
     they touch the robot, as launch/dualgrasp.launch runs them), verify (true | false: the position
     verification before the descent, improved mode only; '' = the config's verify/enabled),
     arm_alignment (calibrate_arm_alignment's file, given to both: the main plans and both watch the right
     arm as the left hand camera sees it; '' = the config's controller/arm_alignment_file),
     perception_config, mode, camera_calibration (perception.launch's config, mode and camera_calibration,
     loaded into ~perception of both as perception.launch gives them to the perception nodes: in the
     improved mode, the joint zero offsets of that camera calibration file, calibrate_hand_camera's, plan
     the left arm where perception places the hand camera; '' = the perception config's mode and
     camera_calibration_file; pass the same values as to perception.launch).
     Needs a Baxter (real or launch/mock_baxter.launch) and /dualgrasp/targets for grasps. -->
<launch>
  <arg name="config" default="$(find dualgrasp)/config/grasp.yaml"/>
  <arg name="gripper_config" default="$(find dualgrasp)/config/gripper.yaml"/>
  <arg name="sync_mode" default=""/>
  <arg name="ik" default=""/>
  <arg name="nice" default="0"/>
  <arg name="respawn" default="false"/>
  <arg name="wait_for_preflight" default="false"/>
  <arg name="verify" default=""/>
  <arg name="arm_alignment" default=""/>
  <arg name="perception_config" default="$(find dualgrasp)/config/perception.yaml"/>
  <arg name="mode" default=""/>
  <arg name="camera_calibration" default=""/>

  <node pkg="dualgrasp" type="aux_controller_node" name="aux_controller" output="screen"
        launch-prefix="nice -n $(arg nice)" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <rosparam command="load" file="$(arg gripper_config)" ns="gripper"/>
    <param name="wait_for_preflight" value="$(arg wait_for_preflight)" type="bool"/>
    <param if="$(eval sync_mode != '')" name="controller/sync_mode" value="$(arg sync_mode)"/>
    <param if="$(eval arm_alignment != '')" name="controller/arm_alignment_file" value="$(arg arm_alignment)"/>
    <!-- perception's camera calibration, by perception.launch's rule: its joint offsets plan the left arm -->
    <rosparam command="load" file="$(arg perception_config)" ns="perception"/>
    <param if="$(eval arg('mode') != '')" name="perception/mode" value="$(arg mode)"/>
    <param if="$(eval arg('camera_calibration') != '')" name="perception/camera_calibration_file"
           value="$(arg camera_calibration)"/>
  </node>
  <node pkg="dualgrasp" type="main_controller_node" name="main_controller" output="screen"
        launch-prefix="nice -n $(arg nice)" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <rosparam command="load" file="$(arg gripper_config)" ns="gripper"/>
    <param name="wait_for_preflight" value="$(arg wait_for_preflight)" type="bool"/>
    <param if="$(eval sync_mode != '')" name="controller/sync_mode" value="$(arg sync_mode)"/>
    <param if="$(eval ik != '')" name="controller/ik" value="$(arg ik)"/>
    <param if="$(eval verify != '')" name="verify/enabled" value="$(arg verify)" type="bool"/>
    <param if="$(eval arm_alignment != '')" name="controller/arm_alignment_file" value="$(arg arm_alignment)"/>
    <!-- perception's camera calibration, by perception.launch's rule: its joint offsets plan the left arm -->
    <rosparam command="load" file="$(arg perception_config)" ns="perception"/>
    <param if="$(eval arg('mode') != '')" name="perception/mode" value="$(arg mode)"/>
    <param if="$(eval arg('camera_calibration') != '')" name="perception/camera_calibration_file"
           value="$(arg camera_calibration)"/>
  </node>
</launch>
