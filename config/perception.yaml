# Localizer parameters (paper sections 3.1-3.3), loaded as private ~params by the launch files.
# Units: metres, seconds, pixels.
# This file is the home of these settings' defaults (dualgrasp.perception.settings): a perception
# file given to a launch file or a CLI (--perception) may hold any part of it and is laid over this
# one; an unknown key (a typo such as `depth: {n_frame: 5}`) is refused with its name and file.

# paper: Eq. 1 mean, Eq. 2 cubic, raw centre pixels (no undistortion), Eq. 8-10 image yaw.
# improved: robust sample, Eq. 2 order by leave-one-depth-out CV, undistorted centres,
#           per-marker depths fused on the table plane, full-circle yaw on the plane.
mode: improved

# Improved mode only: a camera calibration file (calibrate_hand_camera's, ROS camera calibration YAML of
# the whole 1280x800 sensor). When set, marker_detector uses its K and D instead of the robot's
# camera_info (applied to camera_info's window by its roi offsets), and target_localizer its camera pose
# on the hand (dualgrasp.camera_to_hand) instead of the URDF's left_hand -> left_hand_camera joint;
# '' = camera_info's and the URDF's. The paper mode ignores it (and says so in the log).
camera_calibration_file: ''

depth:
  n_frames: 20               # Eq. 1 threshold n: valid frames per depth sample (paper: 20)
  robust_method: sigma_clip  # mean (paper) | median | sigma_clip (improved mode only)
  clip_sigma: 3.0            # sigma_clip threshold [std]
  model_file: ''             # '' -> $(find dualgrasp)/config/depth_model.yaml (the launch files' depth_model
                             # arg and the localizer's ~depth_model_file, when set, take precedence)
  fit_order: cv              # calibrate_depth's improved-mode Eq. 2 order: 0-3 or cv (the paper mode: 3)
  acquire_timeout_s: 10.0    # give up (and warn) if n valid frames do not arrive in time
  max_empty_frames: 30       # consecutive frames without markers before warning (paper Fig. 2)

geometry:
  plane_method: median       # robust centre of the markers' base z for the table plane (improved)
  yaw_method: plane_corners  # improved: plane_corners | pnp_axis ; paper mode always uses Eq. 8-10

targets:
  assign_by: base_y          # base_y (left arm gets larger base y) | pixel (paper: right arm smaller u)
                             # | null (pixel in paper mode, base_y otherwise)
  width_tolerance: 0.02      # |measured - configured| object width allowed [m]
  # Without markers.yaml `objects:`, markers are paired by ascending id (the paper's rule) among the
  # pairs that are this far apart (their centres' distance): a stray marker (any id, anywhere in
  # view) is left out with a warning instead of becoming a grasp point. 0.237 m: the bars of
  # config/scenes (0.30 m long, 5 cm markers inset by their quiet zone). Set it to your object's,
  # or list the objects in markers.yaml. 0 = no width check (the paper's rule exactly: a stray
  # marker with a lower id than the object's is paired; the localizer warns at start).
  default_width: 0.237       # [m]
  # The markers' surface above the table [m] (markers.yaml objects may declare their own
  # height_above_table): the table plane published with the targets (GraspTarget.table_z) is the
  # acquisition's marker plane minus this; a marker off that plane beyond the localizer's
  # plane_tolerance (a marker printed at another size reads at another depth; one lying on the
  # table; a lifted or taller object) is warned about and not paired. 0.04: the bars of config/scenes.
  marker_height_above_table: 0.04

# Eq. 11 in target_localizer, on the frames of hand_detector (/dualgrasp/hands, config/hands.yaml).
selection:
  k: 3                       # Eq. 11: consecutive hand frames the hand must stay on one object
  max_age_s: 2.0             # a hand frame whose image is older than this on arrival is ignored [s]:
                             # the hand detector takes ~37 ms for a hand's first frame and ~8 ms per
                             # tracked frame on one core; hand frames reached the localizer at most
                             # 0.48 s old at load ~5 on 2 cores (hand_selection_latency.test), so 2 s
                             # is a 4x margin; frames of images taken before a reset
                             # (/dualgrasp/reset_selection) are dropped by their stamp anyway
  box_margin_px: 30.0        # grow Eq. 11's box by this on every side (0 = paper) [px]
  latch: true                # keep the selection until /dualgrasp/reset_selection (after each grasp)
  forget_after_s: 1.0        # an object unseen this long stops being a candidate [s]
  hand_timeout_s: 5.0        # a selection is pending (two or more objects, none chosen) and no hand frame has
                             # arrived on /dualgrasp/hands for this long: target_localizer warns (throttled)
                             # that the hand detector is silent [s] (0: never)
