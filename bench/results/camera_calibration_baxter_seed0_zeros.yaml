# Camera calibration written by dualgrasp calibrate_hand_camera (ROS camera calibration layout; K of the whole sensor)
image_width: 1280
image_height: 800
camera_name: left_hand_camera
camera_matrix:
  rows: 3
  cols: 3
  data:
  - 403.1458291664446
  - 0.0
  - 651.3049388392657
  - 0.0
  - 403.9391485429974
  - 405.8217621884648
  - 0.0
  - 0.0
  - 1.0
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data:
  - 0.029209065366931755
  - -0.08400770538932338
  - -0.0010911191230942672
  - 0.0025468824632261995
  - 0.0326370531209274
rectification_matrix:
  rows: 3
  cols: 3
  data:
  - 1.0
  - 0.0
  - 0.0
  - 0.0
  - 1.0
  - 0.0
  - 0.0
  - 0.0
  - 1.0
projection_matrix:
  rows: 3
  cols: 4
  data:
  - 403.1458291664446
  - 0.0
  - 651.3049388392657
  - 0.0
  - 0.0
  - 403.9391485429974
  - 405.8217621884648
  - 0.0
  - 0.0
  - 0.0
  - 1.0
  - 0.0
dualgrasp:
  views_used: 15
  views_dropped: []
  reprojection_rms_px: 0.0287
  rotation_spread_deg:
  - 64.23
  - 56.52
  - 88.02
  hand_eye_method: ANDREFF+joint_offsets
  board_spread_mm: 0.006
  board_translation_spread_mm: 0.002
  board_rotation_spread_deg: 0.0013
  methods:
    ANDREFF:
      board_spread_mm: 1.067
      translation_spread_mm: 1.022
      rotation_spread_deg: 0.0732
      xyz_m:
      - 0.037081
      - 0.010569
      - 0.01671
      rpy_rad:
      - -0.005421
      - 0.005364
      - -1.569541
    TSAI:
      board_spread_mm: 1.1
      translation_spread_mm: 1.055
      rotation_spread_deg: 0.0733
      xyz_m:
      - 0.037058
      - 0.010584
      - 0.016215
      rpy_rad:
      - -0.005448
      - 0.005583
      - -1.569286
    PARK:
      board_spread_mm: 1.1
      translation_spread_mm: 1.057
      rotation_spread_deg: 0.0729
      xyz_m:
      - 0.037066
      - 0.010559
      - 0.016215
      rpy_rad:
      - -0.005403
      - 0.005372
      - -1.569299
    HORAUD:
      board_spread_mm: 1.1
      translation_spread_mm: 1.057
      rotation_spread_deg: 0.0729
      xyz_m:
      - 0.037067
      - 0.010558
      - 0.016215
      rpy_rad:
      - -0.005401
      - 0.005358
      - -1.5693
    DANIILIDIS:
      board_spread_mm: 1.106
      translation_spread_mm: 1.06
      rotation_spread_deg: 0.0745
      xyz_m:
      - 0.037041
      - 0.010676
      - 0.016184
      rpy_rad:
      - -0.005482
      - 0.005594
      - -1.569767
  joint_refinement: null
  joint_offsets:
    side: left
    joints:
    - left_s1
    - left_e0
    - left_e1
    - left_w0
    - left_w1
    offsets_rad:
    - 0.000969064807105401
    - 0.0003214819468492769
    - 0.0013367375014994318
    - -0.002381687293997434
    - -0.00032005087185631983
    offsets_deg:
    - 0.05552
    - 0.01842
    - 0.07659
    - -0.13646
    - -0.01834
    sd_rad:
    - 2.6447353566822713e-06
    - 3.2716782965168154e-06
    - 2.3867714780634917e-06
    - 1.429507610473533e-06
    - 2.488017272476337e-06
  board_plane:
    normal:
    - 0.000436
    - -0.001478
    - 0.999999
    offset_m: -0.101653
    table_z_m: -0.101756
    tilt_deg: 0.0883
  board:
    kind: aprilgrid
    rows: 6
    cols: 8
    tag_size_m: 0.05
    tag_spacing: 0.3
    family: tag36h11
    border_bits: 1
    first_id: 0
    thickness_m: 0.0
  calibrated_window:
  - 0
  - 0
  - 1280
  - 800
  created: 2026-12-18T06:25:02+0000
  views_planned: 15
  initial_camera_info:
    K:
    - 407.1813753215407
    - 0.0
    - 653.3100088479307
    - 0.0
    - 407.98034517145516
    - 404.32095914289783
    - 0.0
    - 0.0
    - 1.0
    D:
    - 0.0261822648956935
    - -0.0753719353169352
    - -0.000978457658614982
    - 0.002295626501783221
    - 0.02927916045158672
  kind: hand_camera_calibration
  camera_to_hand:
    parent_frame: left_hand
    child_frame: left_hand_camera
    xyz:
    - 0.0369244595106914
    - 0.010965895047589557
    - 0.01574457677685709
    quaternion_xyzw:
    - -4.748939897356398e-05
    - 0.003920301986086129
    - -0.7070612969733674
    - 0.7071413941351719
