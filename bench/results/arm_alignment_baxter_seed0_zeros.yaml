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
    - -0.0010677154702865579
    - 0.001016965513242752
    - -0.003816492055036697
    rpy:
    - 0.004013180931650885
    - -0.007920933935554597
    - 0.003832914025901541
  tag_in_gripper:
    xyz:
    - 0.0011938248064334324
    - 0.07093962978535422
    - -0.11779702936416096
    rpy:
    - -3.1415344435005585
    - 0.01151520307785825
    - -0.01542731977968808
  tag:
    family: tag36h11
    id: 100
    size: 0.05
  camera_frame: left_hand_camera
  gripper_frame: right_gripper
  views: 15
  rotation_spread_deg:
  - 42.12462506670401
  - 44.12677759164392
  - 88.8898099038295
  residuals:
    rms_px: 0.22633099614841834
    max_px: 0.5648966336425293
    per_view_rms_px:
    - 0.08632094434299133
    - 0.13384827896324705
    - 0.18374234124168834
    - 0.2403650718919549
    - 0.2520170267099139
    - 0.2912475419684015
    - 0.053903013245959065
    - 0.1869324081666623
    - 0.15414643951978552
    - 0.15307480223005324
    - 0.23888322959910058
    - 0.09536684414361439
    - 0.4979437185569843
    - 0.21956441192448223
    - 0.2361906257883874
  uncertainty:
    correction_position_sd_mm:
    - 0.03516314799557015
    - 0.04192209986799272
    - 0.05361173328526601
    correction_angle_sd_deg:
    - 0.009597897494315314
    - 0.01024436347358214
    - 0.008333467598661819
    tag_position_sd_mm:
    - 0.02634746696328667
    - 0.024934429486234373
    - 0.04573561840763443
    tag_angle_sd_deg:
    - 0.04785303100680196
    - 0.05156086749755252
    - 0.02777421874583509
  cross_check:
    method: SHAH
    correction_difference_mm: 1.0882364917617642
    correction_difference_deg: 0.20523312756425952
    tag_difference_mm: 0.3222888930292627
    tag_difference_deg: 0.1639733518203196
    error: ''
  correction_at_views_mm: 5.436304540459753
  created: '2026-12-18T06:26:35Z'
  source: calibrate_arm_alignment --out /work/wt/comb/out/align/arm_alignment.yaml
    --views 15 --camera-calibration /work/wt/comb/out/cal/result/camera_calibration.yaml
