cmake_minimum_required(VERSION 3.0.2)
project(dualgrasp)

find_package(catkin REQUIRED COMPONENTS
  actionlib_msgs
  baxter_core_msgs
  geometry_msgs
  message_generation
  sensor_msgs
  std_msgs
  trajectory_msgs
  visualization_msgs
)

catkin_python_setup()

add_message_files(DIRECTORY msg FILES
  GraspTarget.msg
  GraspTargetArray.msg
  HandDetection.msg
  HandDetectionArray.msg
  Heartbeat.msg
  MarkerDetection.msg
  MarkerDetectionArray.msg
  SimClockAck.msg
  StreamProgress.msg
)
add_service_files(DIRECTORY srv FILES
  ExecuteArmMotion.srv
  SimClockRegister.srv
  VerifyMarkers.srv
)
add_action_files(DIRECTORY action FILES
  GraspObject.action
)
generate_messages(DEPENDENCIES
  actionlib_msgs geometry_msgs sensor_msgs std_msgs trajectory_msgs visualization_msgs
)

catkin_package(CATKIN_DEPENDS
  actionlib_msgs baxter_core_msgs geometry_msgs message_runtime sensor_msgs std_msgs
  trajectory_msgs visualization_msgs
)

# Executables: thin nodes (*_node) and CLI tools; test/unit/test_install.py checks every
# file of scripts/ is listed here.
catkin_install_python(PROGRAMS
  scripts/aux_controller_node
  scripts/calibrate_arm_alignment
  scripts/calibrate_depth
  scripts/calibrate_hand_camera
  scripts/grasp
  scripts/hand_detector_node
  scripts/localize_bag
  scripts/main_controller_node
  scripts/make_scene_bag
  scripts/marker_detector_node
  scripts/mock_baxter_node
  scripts/perception_demo
  scripts/preflight
  scripts/release
  scripts/robot_urdf
  scripts/run_trials
  scripts/shipped_config
  scripts/sim_clock_node
  scripts/sim_camera_node
  scripts/sim_world_node
  scripts/target_localizer_node
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
)

install(DIRECTORY config data launch urdf
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}
)

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  # Each .test file under test/rostest is one rostest suite.
  file(GLOB DUALGRASP_ROSTESTS RELATIVE ${PROJECT_SOURCE_DIR} test/rostest/*.test)
  foreach(rostest_file ${DUALGRASP_ROSTESTS})
    add_rostest(${rostest_file})
  endforeach()
endif()
