# Table 2, NL_3: one bar with its two markers (ids 0, 1) plus a redundant third marker (id 2)
# lying on the table as interference, natural light, table 0.50 m below the camera.
# Keys and defaults: see table1_base.yaml.
extends: table1_base.yaml
table:
  below_camera: 0.50
objects:
  - name: bar
    length: 0.30
    width: 0.08
    height: 0.04
    pose: {x: 0.66, y: 0.12, yaw: -1.5708}
    ends:
      - marker: {family: tag36h11, id: 0, size: 0.05}
      - marker: {family: tag36h11, id: 1, size: 0.05}
free_markers:
  - {family: tag36h11, id: 2, size: 0.05, pose: {x: 0.50, y: 0.02, yaw: -1.2}}
lighting:
  preset: natural
