# The scene of test/rostest/arm_alignment.test: config/scenes/arm_alignment.yaml (the tag on the true right
# gripper, no bar) with camera_info true, so that the check isolates the arm alignment (the tool runs without a
# hand camera calibration and the error profile has no camera error: camera_info and the URDF's camera are
# right).
extends: ../../../config/scenes/arm_alignment.yaml
calibration_error:
  focal_pct: 0.0
  principal_point_px: [0.0, 0.0]
  distortion_scale: 1.0
  printed_size_pct: 0.0
