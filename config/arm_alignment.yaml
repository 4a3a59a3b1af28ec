# calibrate_arm_alignment: the right arm as the left hand camera sees it. A tag on the right gripper
# is shown to the left hand camera at several poses; one least-squares fit gives the rigid correction
# Z of the right arm (T_seen_urdf) and the tag's mount X on the gripper (T_gripper_tag)
# (dualgrasp.perception.arm_alignment.ArmAlignmentSettings; ``views``: dualgrasp.robot.presentation_poses).
# This file is the home of every default below: a user's file may hold any part of it and is laid
# over this one; unknown keys are refused with their dotted name.
# Units: metres, radians, pixels; degrees and millimetres only where a name says so.

tag:                         # the tag fixed on the right gripper
  family: tag36h11           # AprilTag family (libapriltag): tag36h11 has the fewest false detections
  id: 100                    # an id no scene uses (the grasp targets are 0..99), so a target tag in view is
                             # never taken for it
  size: 0.05                 # edge of the black square [m] (the paper's marker size): about 80 px at 0.25 m

tag_in_gripper:              # NOMINAL mount of the tag plate in the right_gripper frame (fingertips, z along
                             # the fingers): the initial guess only, the fit estimates the true one
  xyz: [0.0, 0.07, -0.12]    # [m]: 7 cm out along the gripper's y (the outer side), 12 cm back up from the
                             # fingertips (hand level)
  rpy: [3.14159265, 0.0, 0.0]  # [rad] (URDF fixed axes): the tag's normal along the gripper's -z, i.e.
                             # facing up (into the camera) when the gripper points down

estimation:
  loss: soft_l1              # scipy least_squares robust loss (linear, soft_l1, huber, cauchy, arctan): a
                             # corner a finger or glare moved by pixels counts linearly, not squared
  f_scale_px: 1.0            # residuals below this [px] count quadratically (corner noise is 0.1-0.3 px;
                             # the arms' non-rigid errors add up to about 1 px at 0.25 m)
  max_iterations: 200        # least_squares max_nfev (about one evaluation per trf iteration; converges in
                             # 5-15 from the nominal guess)
  border_margin_px: 5.0      # a view whose tag has a corner this close to the image edge is left out [px]
                             # (a tag cut by the edge gets a corner off its true place)
  undistorted_detection: true  # find the tag's corners in the image undistorted by the camera model, then map
                             # them back through its distortion: the detector fits straight edges, which a
                             # distorted image does not have; on the raw image, tags off the image centre
                             # had corners 0.15-0.4 px off (bench/results/arm_alignment.md)
  cross_check: true          # also solve with cv2.calibrateRobotWorldHandEye (SHAH) from per-view PnP and
                             # report its difference (the fit does not depend on it)

gates:                       # refuse to write an alignment when the data are poor
  min_views: 8               # usable views (tag found, corners away from the edge); 12 unknowns, 8 numbers
                             # per view: 8 views leave 52 degrees of freedom for the noise
  min_rotation_spread_deg: 15.0  # the gripper must turn at least this much (max - min of the rotation
                             # vector from the mean orientation) about at least TWO of its axes: turned about
                             # one axis only, the tag's offset along it cannot be told from the correction's
                             # translation; the default views turn 90 deg about z and 40 about x, y
  max_reprojection_rms_px: 1.5   # RMS corner reprojection error of the fit [px]: above it the arm's error is
                             # not rigid (1.5 px is ~0.9 mm at 0.25 m), tf's poses are not the images' (wrong
                             # stamp, the arm still moving) or the tag moved on the gripper
  max_correction_mm: 20.0    # largest displacement the correction gives a gripper position of the views
                             # [mm]: a mount error beyond it is not a calibration residual, something is wrong
  max_correction_deg: 3.0    # largest rotation of the correction [deg] (same reason)

views:                       # the right gripper's presentations of its tag under the left camera, which holds
                             # still at grasp.yaml plan.start_left (dualgrasp.robot.presentation_poses)
  count: 15                  # number of presentations
  center_offset_m: [0.0, -0.15]  # the middle of the tag positions, from the camera's foot point in the base xy
                             # plane [m]: towards the right arm (-y), where its grasps are, and away from the left hand
  aim_spread_m: 0.10         # the tag up to this far from that middle along base x and y [m] (it crosses the
                             # image: the correction's rotation needs a lever)
  height_range_m: [0.20, 0.45]  # the tag this far below the camera [m] (min, max; ~100-45 px tags at the start
                             # pose): 0.20 keeps the right hand ~0.1 m below the left one; 0.45 reaches down
                             # to the grasp heights of the lower tables
  max_yaw_deg: 45.0          # the tag turned about its normal (the gripper about its fingers' axis) up to +- this [deg]
  max_tilt_deg: 20.0         # and tilted about its own x and y up to +- this [deg]: rotations about several axes
                             # tell the tag's mount from the correction (the 15 deg spread gate needs them)
  candidates: 400            # quasi-random candidate poses the N spread-out ones are chosen from
