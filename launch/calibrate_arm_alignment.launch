<?xml version="1.0"?>
<!-- The left hand camera measures where the right arm really is (scripts/calibrate_arm_alignment): the
     right gripper presents the tag fixed on it (config/arm_alignment.yaml) below the camera at the
     controllers' start pose; writes the arm alignment file (grasp.yaml controller arm_alignment_file).
     Calibrate the hand camera first; the robot must be enabled; both arms move.
     Args: out (file; default ~/.ros/dualgrasp_arm_alignment.yaml), camera_calibration (the hand camera
     calibration, empty = camera_info and the URDF's camera), config (settings file; empty =
     config/arm_alignment.yaml), views (empty = the config's), dry_run (true: only move the left arm to the
     view pose and print the presentations). -->
<launch>
  <arg name="out" default="$(env HOME)/.ros/dualgrasp_arm_alignment.yaml"/>
  <arg name="camera_calibration" default=""/>
  <arg name="config" default=""/>
  <arg name="views" default=""/>
  <arg name="dry_run" default="false"/>

  <node pkg="dualgrasp" type="calibrate_arm_alignment" name="calibrate_arm_alignment" output="screen" required="true"
        args="$(eval '--out ' + arg('out') + (' --camera-calibration ' + arg('camera_calibration') if arg('camera_calibration') else '') + (' --config ' + arg('config') if arg('config') else '') + (' --views ' + str(arg('views')) if str(arg('views')) else '') + (' --dry-run' if str(arg('dry_run')).lower() == 'true' else ''))"/>
</launch>
