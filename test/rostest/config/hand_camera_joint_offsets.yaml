# calibrate_hand_camera settings of test/rostest/hand_camera_calibration.test (laid over
# config/hand_camera_calibration.yaml): also estimate the left arm's joint zeros the test's error profile injects.
estimation:
  joint_offsets: [left_s1, left_e0, left_e1, left_w0, left_w1]
