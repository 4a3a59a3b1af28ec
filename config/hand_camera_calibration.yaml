# calibrate_hand_camera: the left arm's view poses over the board, the estimation and its quality
# gates (dualgrasp.perception.hand_eye.HandEyeSettings, dualgrasp.robot.view_poses.ViewPoseSettings).
# This file is the home of every default below: a user's file (calibrate_hand_camera --config FILE)
# may hold any part of it and is laid over this one; unknown keys are refused with their dotted name.
# Units: metres, degrees (the names say which), pixels.

views:                       # where the hand camera looks at the board from (dualgrasp.robot.view_poses)
  count: 15                  # number of views
  distance_m: 0.40           # camera to board centre along the optical axis [m]
  distance_spread: 0.15      # distances vary by +- this fraction of distance_m
  max_tilt_deg: 30.0         # rotation about the camera's x and y axes (the camera orbits the board
                             # centre and keeps looking at it) up to +- this [deg]
  max_roll_deg: 45.0         # rotation about the optical axis up to +- this [deg]
  aim_spread_m: 0.08         # the optical axis aims at a point up to this far from the board centre
                             # [m] (moves the board across the image: distortion needs the corners)
  candidates: 400            # quasi-random candidate poses the N spread-out views are chosen from

estimation:
  methods: [TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS]  # cv2.calibrateHandEye methods run (all reported)
  refine_jointly: false      # after hand-eye: one least-squares fit of the camera in the hand, the
                             # board in base and the intrinsics to every corner (reprojection error)
  fix_k3: false              # hold the camera_info's k3 (radial r^6 term) fixed in calibrateCamera
  min_tags_per_view: 4       # a view with fewer board tags detected is dropped
  border_margin_px: 5.0      # a tag with a corner this close to the image edge is left out [px]
  max_corner_residual_px: 1.0  # after a first calibrateCamera, tags with a corner off by more (or by
                             # more than 4 x the RMS, when that is larger) are dropped and it runs again [px]
  undistorted_redetections: 1  # then find the board again in the images undistorted by that
                             # calibration (straight edges for the detector) and calibrate again
  joint_offsets: []          # estimate the zero offsets of these left arm joints with the camera in
                             # the hand (e.g. [left_s1, left_e0, left_e1, left_w0, left_w1]: s0 and w2
                             # cannot be told from the board's pose and the camera's); [] = none.
                             # Perception and both controllers then use them (the calibration file).

gates:                       # refuse to write a calibration when the data are poor
  min_views: 8               # usable views (each with >= min_tags_per_view tags)
  min_rotation_spread_deg: 20.0  # the hand's rotation must span at least this about each of its
                             # axes (max - min of the rotation vector from the mean orientation)
  max_reprojection_rms_px: 0.5   # calibrateCamera RMS reprojection error [px]
  max_board_spread_mm: 3.0   # hand-eye residual: RMS spread of the board's corners in base across views [mm]
  max_joint_offset_deg: 1.0  # a joint zero offset larger than this is refused (an arm's zeros drift by
                             # tenths of a degree between calibrations; Rethink: calibrate monthly) [deg]
  max_joint_offset_sd_deg: 0.05  # a joint zero offset the views determine more loosely (1-sigma) is refused [deg]
