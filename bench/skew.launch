<?xml version="1.0"?>
<!-- Mock Baxter + auxiliary controller for bench/bench_skew.py (the bench itself is the main side). -->
<launch>
  <include file="$(find dualgrasp)/launch/mock_baxter.launch">
    <arg name="publish_state" value="false"/>
  </include>
  <param name="mock_baxter/start_calibrated" value="true"/>
  <node pkg="dualgrasp" type="aux_controller_node" name="aux_controller" output="log">
    <rosparam command="load" file="$(find dualgrasp)/config/grasp.yaml"/>
  </node>
</launch>
