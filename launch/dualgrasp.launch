<?xml version="1.0"?>
<!-- dualgrasp on a Baxter (real, or launch/mock_baxter.launch + the simulated camera):
     perception (launch/perception.launch) and, with controllers:=true, the main and auxiliary
     arm controllers; rviz:=true opens config/dualgrasp.rviz.
     Args: camera, config, mode, markers, depth_model, n_frames (passed to perception.launch),
     controllers (false), rviz (false). -->
<launch>
  <arg name="camera" default="/cameras/left_hand_camera"/>
  <arg name="config" default="$(find dualgrasp)/config/perception.yaml"/>
  <arg name="mode" default=""/>
  <arg name="markers" default="$(find dualgrasp)/config/markers.yaml"/>
  <arg name="depth_model" default="$(find dualgrasp)/config/depth_model.yaml"/>
  <arg name="n_frames" default=""/>
  <arg name="controllers" default="false"/>
  <arg name="rviz" default="false"/>

  <include file="$(find dualgrasp)/launch/perception.launch">
    <arg name="camera" value="$(arg camera)"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="markers" value="$(arg markers)"/>
    <arg name="depth_model" value="$(arg depth_model)"/>
    <arg name="n_frames" value="$(arg n_frames)"/>
  </include>

  <!-- ============ CONTROLLERS (another issue): main + auxiliary arm controllers ============
       Off by default until that issue lands; controllers:=true includes launch/controllers.launch. -->
  <include if="$(arg controllers)" file="$(find dualgrasp)/launch/controllers.launch"/>
  <!-- ====================================================================================== -->

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find dualgrasp)/config/dualgrasp.rviz"/>
</launch>
