# Arm alignment calibration (calibrate_arm_alignment, dualgrasp.ros.arm_alignment_calibration): no bar
# on the workbench; a tag fixed on the RIGHT gripper, which the right arm presents under the left hand
# camera held at the controllers' start pose. The workbench is 0.50 m below table1_base.yaml's camera
# (z = -0.20 m), natural light; camera_info's errors of table1_base.yaml apply (the tool is run with the
# hand camera calibration). The tag is a MEASURED print, as a calibration board is (its printed size is
# what config/arm_alignment.yaml says; table1_base's 0.5 % print error is for the bars' markers).
# The tag's pose_in_gripper is the TRUE mount, 1-2 mm / about 1 deg from the nominal one the
# calibration starts from (config/arm_alignment.yaml: [0, 0.07, -0.12], [pi, 0, 0]).
# Keys and defaults: see table1_base.yaml.
extends: table1_base.yaml
table:
  below_camera: 0.50
lighting:
  preset: natural
objects: []                  # no bars (table1_base's bar replaced by none)
variants: {}                 # table1_base's variants place bars: none here
gripper_markers:
  - side: right
    marker: {family: tag36h11, id: 100, size: 0.05, printed_size: 0.05}
    pose_in_gripper:
      xyz: [0.001, 0.071, -0.118]
      rpy: [3.1416, 0.01, -0.015]
