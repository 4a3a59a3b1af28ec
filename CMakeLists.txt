cmake_minimum_required(VERSION 3.0.2)
project(dualgrasp)

find_package(catkin REQUIRED COMPONENTS
  message_generation
  std_msgs
  geometry_msgs
  sensor_msgs
  trajectory_msgs
  visualization_msgs
  actionlib_msgs
  baxter_core_msgs
)

catkin_python_setup()

add_message_files(DIRECTORY msg FILES
  MarkerDetection.msg
  MarkerDetectionArray.msg
  GraspTarget.msg
  GraspTargetArray.msg
  HandDetection.msg
  HandDetectionArray.msg
)
add_service_files(DIRECTORY srv FILES
  ExecuteArmMotion.srv
)
add_action_files(DIRECTORY action FILES
  GraspObject.action
)
generate_messages(DEPENDENCIES
  std_msgs geometry_msgs sensor_msgs trajectory_msgs visualization_msgs actionlib_msgs
)

catkin_package(CATKIN_DEPENDS
  message_runtime std_msgs geometry_msgs sensor_msgs trajectory_msgs visualization_msgs
  actionlib_msgs baxter_core_msgs
)

# Executables: nodes and CLI tools (thin wrappers around src/dualgrasp).
# Every file in scripts/ is an executable (nodes have a _node suffix, CLI tools do not).
file(GLOB DUALGRASP_SCRIPTS RELATIVE ${PROJECT_SOURCE_DIR} scripts/*)
if(DUALGRASP_SCRIPTS)
  catkin_install_python(PROGRAMS ${DUALGRASP_SCRIPTS}
    DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
  )
endif()

install(DIRECTORY launch config urdf data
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
