# Arm alignment written by dualgrasp calibrate_arm_alignment (dualgrasp.perception.arm_alignment).
# correction = Z = T_seen_urdf: the right arm's poses as the left hand camera sees them = Z @ the URDF's
# (a rigid transform in base; xyz [m], rpy [rad], URDF fixed axes = scipy "xyz"). tag_in_gripper = X,
# the tag plate in right_gripper. Use: grasp.yaml arm_alignment_file: <this file>; the main controller then
# plans the right arm with FK' = Z @ FK and IK'(T) = IK(inv(Z) @ T). Valid while neither arm's mount,
# the camera's calibration nor the left arm's view pose change; calibrate again after any of them.
arm_alignment:
  side: right
  correction:
    xyz:
    - -2.0897749625578296e-05
    - 0.00302348839080204
    - -0.005908878370835162
    rpy:
    - 0.006397118358034257
    - -0.010481205547428374
    - 0.0023344155692896526
  tag_in_gripper:
    xyz:
    - 0.0012159111419191803
    - 0.07096095236701505
    - -0.11781582097394341
    rpy:
    - -3.140693959698187
    - 0.011734375521958107
    - -0.015434963381229247
  tag:
    family: tag36h11
    id: 100
    size: 0.05
  camera_frame: left_hand_camera
  gripper_frame: right_gripper
  views: 15
  rotation_spread_deg:
  - 42.12463101351189
  - 44.126756119991576
  - 88.88979802509968
  residuals:
    rms_px: 0.24591394285920196
    max_px: 0.5395154569143713
    per_view_rms_px:
    - 0.05277886524054582
    - 0.16156713488333993
    - 0.17884641786741007
    - 0.25157117048440336
    - 0.35089363835994064
    - 0.2856939487704888
    - 0.06874532253807479
    - 0.21436120118988192
    - 0.18641469572543895
    - 0.16099813652195916
    - 0.2650663024533762
    - 0.14808513569582793
    - 0.5024855392729848
    - 0.2464732355185078
    - 0.2478232859948355
  uncertainty:
    correction_position_sd_mm:
    - 0.03847878347454582
    - 0.04563448025485263
    - 0.05828520022550545
    correction_angle_sd_deg:
    - 0.010428721541628634
    - 0.011134809178138983
    - 0.009056900255146882
    tag_position_sd_mm:
    - 0.02862813032576666
    - 0.02709065838107261
    - 0.049692776304607666
    tag_angle_sd_deg:
    - 0.051971059056809855
    - 0.05600882912516323
    - 0.030177349689104637
  cross_check:
    method: SHAH
    correction_difference_mm: 0.8155897195375129
    correction_difference_deg: 0.20618680885398424
    tag_difference_mm: 0.17788304194399873
    tag_difference_deg: 0.13905875635638718
    error: ''
  correction_at_views_mm: 6.320438609964372
  created: '2026-12-18T00:03:28Z'
  source: calibrate_arm_alignment --out /work/wt/aa/out/align/baxter_s0.yaml --views
    15 --camera-calibration /work/wt/layers/out/c23/calib/result/camera_calibration.yaml
