# The simulated workcell's table with calibrate_hand_camera's board on it (test/rostest/hand_camera_calibration.test):
# the shipped board (config/calibration_board.yaml: 8 x 6 tag36h11, 50 mm black squares, spacing 0.3) as free
# markers, laid out as dualgrasp.sim.hand_eye_experiment.board_scene lays it (ids from the bottom-left, along x,
# then y; board frame = the markers' orientation), centred at (0.65, 0.12) in base, yawed 0.15 rad, printed at its
# nominal size (a calibration board is measured). The camera and the calibration errors are the bench's
# (config/scenes/table1_base.yaml): the left arm's start pose there puts the hand camera 0.40 m above the table,
# looking straight down at the board; camera_info is off by focal +1 %, principal point (+2, -1.5) px,
# distortion x 0.9. No bar. Regenerate the markers from the board file if it changes (the check node compares).
seed: 0
camera:
  joint_angles: [-0.7441, -1.1298, -0.4112, 1.5767, 0.1869, 1.163, -0.4091]
  mode: [1280, 800]
calibration_error:
  focal_pct: 1.0
  principal_point_px: [2.0, -1.5]
  distortion_scale: 0.9
  printed_size_pct: 0.0
table:
  z: -0.10
  center: [0.70, 0.10]
  size: [1.40, 1.80]
objects: []
free_markers:
  - {family: tag36h11, id: 0, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.449338, y: -0.074672, yaw: 0.15}}
  - {family: tag36h11, id: 1, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.513608, y: -0.064959, yaw: 0.15}}
  - {family: tag36h11, id: 2, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.577879, y: -0.055246, yaw: 0.15}}
  - {family: tag36h11, id: 3, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.642149, y: -0.045532, yaw: 0.15}}
  - {family: tag36h11, id: 4, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.706419, y: -0.035819, yaw: 0.15}}
  - {family: tag36h11, id: 5, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.770689, y: -0.026105, yaw: 0.15}}
  - {family: tag36h11, id: 6, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.834959, y: -0.016392, yaw: 0.15}}
  - {family: tag36h11, id: 7, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.899229, y: -0.006678, yaw: 0.15}}
  - {family: tag36h11, id: 8, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.439625, y: -0.010402, yaw: 0.15}}
  - {family: tag36h11, id: 9, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.503895, y: -0.000689, yaw: 0.15}}
  - {family: tag36h11, id: 10, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.568165, y: 0.009025, yaw: 0.15}}
  - {family: tag36h11, id: 11, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.632435, y: 0.018738, yaw: 0.15}}
  - {family: tag36h11, id: 12, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.696705, y: 0.028452, yaw: 0.15}}
  - {family: tag36h11, id: 13, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.760975, y: 0.038165, yaw: 0.15}}
  - {family: tag36h11, id: 14, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.825246, y: 0.047879, yaw: 0.15}}
  - {family: tag36h11, id: 15, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.889516, y: 0.057592, yaw: 0.15}}
  - {family: tag36h11, id: 16, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.429911, y: 0.053868, yaw: 0.15}}
  - {family: tag36h11, id: 17, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.494181, y: 0.063581, yaw: 0.15}}
  - {family: tag36h11, id: 18, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.558452, y: 0.073295, yaw: 0.15}}
  - {family: tag36h11, id: 19, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.622722, y: 0.083008, yaw: 0.15}}
  - {family: tag36h11, id: 20, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.686992, y: 0.092722, yaw: 0.15}}
  - {family: tag36h11, id: 21, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.751262, y: 0.102435, yaw: 0.15}}
  - {family: tag36h11, id: 22, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.815532, y: 0.112149, yaw: 0.15}}
  - {family: tag36h11, id: 23, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.879802, y: 0.121862, yaw: 0.15}}
  - {family: tag36h11, id: 24, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.420198, y: 0.118138, yaw: 0.15}}
  - {family: tag36h11, id: 25, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.484468, y: 0.127851, yaw: 0.15}}
  - {family: tag36h11, id: 26, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.548738, y: 0.137565, yaw: 0.15}}
  - {family: tag36h11, id: 27, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.613008, y: 0.147278, yaw: 0.15}}
  - {family: tag36h11, id: 28, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.677278, y: 0.156992, yaw: 0.15}}
  - {family: tag36h11, id: 29, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.741548, y: 0.166705, yaw: 0.15}}
  - {family: tag36h11, id: 30, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.805819, y: 0.176419, yaw: 0.15}}
  - {family: tag36h11, id: 31, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.870089, y: 0.186132, yaw: 0.15}}
  - {family: tag36h11, id: 32, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.410484, y: 0.182408, yaw: 0.15}}
  - {family: tag36h11, id: 33, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.474754, y: 0.192121, yaw: 0.15}}
  - {family: tag36h11, id: 34, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.539025, y: 0.201835, yaw: 0.15}}
  - {family: tag36h11, id: 35, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.603295, y: 0.211548, yaw: 0.15}}
  - {family: tag36h11, id: 36, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.667565, y: 0.221262, yaw: 0.15}}
  - {family: tag36h11, id: 37, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.731835, y: 0.230975, yaw: 0.15}}
  - {family: tag36h11, id: 38, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.796105, y: 0.240689, yaw: 0.15}}
  - {family: tag36h11, id: 39, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.860375, y: 0.250402, yaw: 0.15}}
  - {family: tag36h11, id: 40, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.400771, y: 0.246678, yaw: 0.15}}
  - {family: tag36h11, id: 41, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.465041, y: 0.256392, yaw: 0.15}}
  - {family: tag36h11, id: 42, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.529311, y: 0.266105, yaw: 0.15}}
  - {family: tag36h11, id: 43, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.593581, y: 0.275819, yaw: 0.15}}
  - {family: tag36h11, id: 44, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.657851, y: 0.285532, yaw: 0.15}}
  - {family: tag36h11, id: 45, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.722121, y: 0.295246, yaw: 0.15}}
  - {family: tag36h11, id: 46, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.786392, y: 0.304959, yaw: 0.15}}
  - {family: tag36h11, id: 47, size: 0.05, printed_size: 0.05, quiet_zone_cells: 1, pose: {x: 0.850662, y: 0.314672, yaw: 0.15}}
