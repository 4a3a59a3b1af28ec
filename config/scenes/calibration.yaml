# Calibration scene set for the depth model (Eq. 2): one bar under the camera at table heights
# other than Table 1's, from 0.28 m to 0.72 m below the camera. Select one with
# `--variant h0280` ... `--variant h0720` (make_scene_bag) or load_scene(path, variant=...).
# The calibration errors of table1_base.yaml apply (they are what Eq. 2 must absorb).
# Keys and defaults: see table1_base.yaml.
extends: table1_base.yaml
table:
  below_camera: 0.50
variants:
  h0280: {table: {below_camera: 0.28}}
  h0330: {table: {below_camera: 0.33}}
  h0380: {table: {below_camera: 0.38}}
  h0430: {table: {below_camera: 0.43}}
  h0480: {table: {below_camera: 0.48}}
  h0530: {table: {below_camera: 0.53}}
  h0580: {table: {below_camera: 0.58}}
  h0630: {table: {below_camera: 0.63}}
  h0680: {table: {below_camera: 0.68}}
  h0720: {table: {below_camera: 0.72}}
