# Error profile of test/rostest/arm_alignment.test (dualgrasp.sim.errors.load_profile, laid over
# config/sim_errors/ideal.yaml): a robot whose only errors are its two arms' mounts on the torso (the URDF's
# measured mounts are off by this much). The arms go exactly where they are commanded, the hand camera sits
# where the URDF says on the left hand, so what calibrate_arm_alignment must find is the right arm's mount
# error as the left camera sees it: Z = inv(M_left) @ M_right, M_side = true pose @ inv(URDF pose) of any
# frame of that arm (rigid: no joint errors). The sd are about twice the baxter profile's, so that the
# injected Z is well above the tolerances; the check node reads the truth and checks Z's size.
seed: 0
kinematics:
  mount_xyz_sd_m: [0.002, 0.002, 0.002]          # <side>_torso_arm_mount origin error, sd [m]
  mount_rpy_sd_rad: [0.007, 0.007, 0.007]        # ... rpy error, sd [rad] (0.4 deg)
