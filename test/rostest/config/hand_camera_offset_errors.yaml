# Error profile of test/rostest/hand_camera_calibration.test (dualgrasp.sim.errors.load_profile, laid over
# config/sim_errors/ideal.yaml): a robot whose only errors are its left hand camera's pose on the hand and
# the zeros of five left arm joints. The arm goes exactly where it is commanded (no sag, no mount error), so
# what calibrate_hand_camera must find is this camera offset and, estimating the joint zeros
# (test/rostest/config/hand_camera_joint_offsets.yaml), those zeros: seed 0 draws, SDK order s0 .. w2,
# (0, -0.1145, -0.0381, -0.1575, 0.2809, 0.0377, 0) deg (mechanical = encoder - offset).
# Seed 0 draws, for the left camera in its nominal frame, xyz (2.27, -2.60, 0.78) mm (3.5 mm) and a rotation
# of 0.82 deg; the check node reads the draw from the mock's dualgrasp/sim/robot_errors and checks its size.
seed: 0
kinematics:
  camera_xyz_sd_m: [0.002, 0.002, 0.002]      # true hand camera in the nominal left_hand_camera frame, sd [m]
  camera_rpy_sd_rad: [0.015, 0.015, 0.015]    # ... rotation sd [rad] (0.86 deg)
  # and the left arm's zeros of the five joints the calibration can tell (s1 e0 e1 w0 w1; s0 and w2 are
  # taken by the board's pose and the camera's), which hand_camera_joint_offsets.yaml has it estimate
  joint_zero_offset_sd_rad: [0.0, 0.0035, 0.0035, 0.0035, 0.0035, 0.0035, 0.0]   # sd [rad] (0.2 deg)
