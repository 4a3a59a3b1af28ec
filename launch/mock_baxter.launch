<?xml version="1.0"?>
<!-- Kinematic Baxter mock speaking Baxter's ROS API (/robot/..., /ExternalTools/...), the URDF on
     /robot_description and robot_state_publisher turning /robot/joint_states into TF.
     Args: config (parameter file of the mock, see config/mock_baxter.yaml),
           start_enabled, publish_state (robot_state_publisher on/off). -->
<launch>
  <arg name="config" default="$(find dualgrasp)/config/mock_baxter.yaml"/>
  <arg name="start_enabled" default="true"/>
  <arg name="publish_state" default="true"/>

  <include file="$(find dualgrasp)/launch/robot_description.launch">
    <arg name="publish_state" value="$(arg publish_state)"/>
  </include>

  <node pkg="dualgrasp" type="mock_baxter_node" name="mock_baxter" output="screen" required="true">
    <rosparam command="load" file="$(arg config)"/>
    <param name="start_enabled" value="$(arg start_enabled)"/>
  </node>
</launch>
