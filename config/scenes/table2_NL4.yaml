# Table 2, NL_4: two bars with four markers (ids 0, 1 on bar_a; 2, 3 on bar_b) and a hand over
# bar_b (the operator selects it), natural light, table 0.50 m below the camera.
# The hand is the photo cut-out data/hand/hand_rgba.png (see data/hand/README.md), fingers
# pointing towards the robot (rotation -90 deg); its centre is the palm's centre.
# Keys and defaults: see table1_base.yaml.
extends: table1_base.yaml
table:
  below_camera: 0.50
objects:
  - name: bar_a
    length: 0.30
    width: 0.08
    height: 0.04
    pose: {x: 0.74, y: 0.12, yaw: -1.5708}
    ends:
      - marker: {family: tag36h11, id: 0, size: 0.05}
      - marker: {family: tag36h11, id: 1, size: 0.05}
  - name: bar_b
    length: 0.30
    width: 0.08
    height: 0.04
    color: [80, 170, 90]
    pose: {x: 0.52, y: 0.12, yaw: -1.5708}
    ends:
      - marker: {family: tag36h11, id: 2, size: 0.05}
      - marker: {family: tag36h11, id: 3, size: 0.05}
hand:
  over_object: bar_b          # or pixel: [u, v] (raw image pixels of the hand centre)
  pixel_offset: [0.0, 0.0]    # default [0, 0] [px]
  scale: 0.45                 # default 1.0: image pixels per cut-out pixel
  rotation: -1.5708           # default 0 [rad], counter-clockwise on screen
  # image: data/hand/hand_rgba.png   # default; center_px: its hand centre (default from README)
lighting:
  preset: natural
