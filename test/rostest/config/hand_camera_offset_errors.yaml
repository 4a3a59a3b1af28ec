# Error profile of test/rostest/hand_camera_calibration.test (dualgrasp.sim.errors.load_profile, laid over
# config/sim_errors/ideal.yaml): a robot whose only error is its left hand camera's pose on the hand. The arm
# goes exactly where it is commanded and its URDF is true, so the camera-to-hand floor the arm's own errors set
# (bench/results/hand_camera_calibration.md) is zero and what calibrate_hand_camera must find is this offset.
# Seed 0 draws, for the left camera in its nominal frame, xyz (2.27, -2.60, 0.78) mm (3.5 mm) and a rotation
# of 0.82 deg; the check node reads the draw from the mock's dualgrasp/sim/robot_errors and checks its size.
seed: 0
kinematics:
  camera_xyz_sd_m: [0.002, 0.002, 0.002]      # true hand camera in the nominal left_hand_camera frame, sd [m]
  camera_rpy_sd_rad: [0.015, 0.015, 0.015]    # ... rotation sd [rad] (0.86 deg)
