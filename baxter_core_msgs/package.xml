<?xml version="1.0"?>
<package format="3">
  <name>baxter_core_msgs</name>
  <version>1.2.0</version>
  <description>
    Stand-in for Rethink Robotics' baxter_core_msgs (Baxter SDK 1.2.0): the same message and
    service definitions, so that MD5 sums match the real robot and recorded bags. Built by
    dualgrasp's workspace only when the real package is not installed.
  </description>
  <maintainer email="dualgrasp@example.com">dualgrasp engineers</maintainer>
  <license>BSD</license>
  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
</package>
