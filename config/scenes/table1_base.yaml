# Base scene of the paper's Experiment 1 (Table 1): one marked bar on the workbench, seen from
# above by Baxter's left hand camera. The ten Table 1 scenes (table1_{NL,EL}_d{1..5}.yaml)
# extend this file; they change only the table height and the lighting. Every key below is
# documented with its default (the value the loader uses when the key is absent).
# Units: metres, radians (REP-103), frame `base`; colours BGR 0..255.
# Load with dualgrasp.sim.scene.load_scene(path, variant=...) or `make_scene_bag --variant ...`.

seed: 0                      # default 0: sensor-noise seed (make_scene_bag --seed overrides)

camera:
  # Exactly one of `joint_angles` (left arm s0 s1 e0 e1 w0 w1 w2 [rad], FK through urdf/baxter.urdf)
  # or `pose: {position: [x, y, z], rpy: [r, p, y]}` of the optical frame left_hand_camera.
  # These angles put the camera at about (0.62, 0.12, 0.30) looking straight down, image right =
  # the robot's right (-y), image down = towards the robot (-x). Vary the table, not the arm.
  joint_angles: [-0.7441, -1.1298, -0.4112, 1.5767, 0.1869, 1.163, -0.4091]
  # other_joints: {right_s0: 0.0, head_pan: 0.0}  # default: right arm at neutral, head_pan 0
  # frame_id: left_hand_camera                    # default (a leading slash is stripped)
  mode: [1280, 800]          # default [1280, 800]; any Baxter mode. Smaller modes are a window of the
                             # 1280x800 sensor, as on the robot: same fx, camera_info K of the full
                             # sensor, P shifted by the window, roi = the window, binning 1
  # window: [320, 200]       # default: centred (Baxter's default); top-left sensor pixel of the window
  rate: 20.0                 # default 20 Hz (Baxter's hand camera fps is not documented)
  blur_sigma: 0.6            # default 0.6 px: optical blur (Gaussian sigma)
  noise_sigma: 2.0           # default 2.0 DN: sensor noise (Gaussian, per channel; after the tone curve)
  # Image formation as a real camera's (sim/render.py ImageFormer); every default below leaves the render
  # as it is without these keys. bench/results/real_corners.md fits them to a real photo.
  # focus_distance: 0.45     # default none [m]: no defocus. Set: each pixel is blurred by its depth z, a disc
                             # of fx * aperture * |1/z - 1/focus_distance| px (sigma a quarter of it, with
                             # blur_sigma in quadrature)
  # aperture: 0.001          # default 0.001 m: lens aperture diameter (defocus only)
  # read_noise: 0.0          # default 0 DN: sensor read noise (linear signal, before the tone curve, per channel)
  # shot_noise: 0.0          # default 0 DN per DN: shot-noise variance per DN of linear signal (DN per electron);
                             # variance = read_noise^2 + shot_noise * signal
  # gamma: 1.0               # default 1 (linear): tone curve 255 (signal / 255)^(1 / gamma) after the sensor's
                             # clip at 255
  # exposure: 1.0            # default 1: exposure gain on the linear signal (clipped at 255); 'auto': the
                             # auto-exposure controller below moves it frame by frame (a camera opened without
                             # fixed exposure and gain)
  # auto_exposure: {target_mean: 110.0, rate: 0.5, jitter: 0.02, min_gain: 0.25, max_gain: 4.0}
                             # defaults: after each frame gain *= (target_mean / frame mean)^rate * exp(jitter N),
                             # clipped to [min_gain, max_gain] (seeded by `seed`)
  # exposure_time: 0.01      # default 0.01 s: the motion blur of render(camera_twist=...) spans this
  # jpeg_quality: 90         # default none; 1-100: every frame through JPEG (cv2.imencode / imdecode)
  # true_intrinsics: {fx, fy, cx, cy, D}  # default: camera.py BAXTER_LEFT_HAND_1280x800

calibration_error:           # what camera_info (nominal) gets wrong w.r.t. the true lens
  focal_pct: 1.0             # default 0: nominal fx, fy = true * (1 + focal_pct / 100)
  principal_point_px: [2.0, -1.5]   # default [0, 0]: nominal cx, cy = true + these [px]
  distortion_scale: 0.9      # default 1: nominal D = true D * distortion_scale
  printed_size_pct: 0.5      # default 0: printed black square = nominal size * (1 + pct / 100)

table:
  # Exactly one of `z` (surface height in base [m]) or `below_camera` (camera height above it [m]).
  below_camera: 0.50
  center: [0.70, 0.10]       # default [0.70, 0.10]: rectangle centre (x, y) in base
  size: [1.40, 1.80]         # default [1.40, 1.80]: rectangle size (x, y)
  floor_color: [60, 60, 64]  # default: what is seen past the table's edge
  texture:
    kind: wood               # default wood (grain + rings) | noise (blotchy)
    seed: 7                  # default 0
    color: [120, 160, 190]   # default [120, 160, 190] (light wood)
    contrast: 0.25           # default 0.25: relative amplitude of the texture
    texel: 0.002             # default 0.002 m per texel

objects:
  - name: bar                # required, unique
    length: 0.30             # required: x size [m] (end 0 at -x, end 1 at +x)
    width: 0.08              # required: y size
    height: 0.04             # required: z size (it stands on the table)
    color: [70, 140, 215]    # default [70, 140, 215]: top face (sides drawn darker)
    pose: {x: 0.62, y: 0.12, yaw: -1.5708}   # required x, y; yaw default 0 (-90 deg: end 0 on
                                              # the robot's left, markers upright in the image)
    ends:                    # exactly two; `marker` may be omitted for an unmarked end
      - marker:
          family: tag36h11   # default tag36h11 (or tag25h9, tag16h5, an OpenCV DICT_* name)
          id: 0              # required
          size: 0.05         # required: NOMINAL black-square edge [m] (config/markers.yaml)
          # printed_size: 0.05025   # default size * (1 + printed_size_pct / 100)
          quiet_zone_cells: 1       # default 1: white border in code cells
          offset: [0.0, 0.0]        # default [0, 0]: [inward from the end, across +y] [m]
          yaw: 0.0                  # default 0: in-plane rotation on the bar [rad]
      - marker: {family: tag36h11, id: 1, size: 0.05}

free_markers: []             # default none: interference markers on the table,
                             # each {family, id, size, pose: {x, y, yaw}}

# gripper_markers: []        # default none: markers fixed on a gripper (a plate on its side); they move with
#                            # the TRUE gripper (sim_world renders them at the mock's true <side>_gripper pose at
#                            # each capture, moved by a held bar's compliance like the camera). Each:
#   - side: right            # required: left | right: the marker rides on the frame <side>_gripper (URDF: at
#                            # the fingertips, z along the fingers)
#     marker: {family: tag36h11, id: 100, size: 0.05}   # family, id (required, unique in the scene), size
#                            # (required), printed_size, quiet_zone_cells: as a bar end's marker above
#     pose_in_gripper:       # required: the TRUE pose of the marker frame in <side>_gripper; the marker frame
#                            # is the one of every marker: origin at the centre, x right and y up as printed,
#                            # z the face normal, out of the printed face (a table marker's z is base +z)
#       xyz: [0.0, 0.07, -0.12]   # required [m]
#       rpy: [3.1416, 0.0, 0.0]   # default [0, 0, 0] [rad]: fixed-axis roll, pitch, yaw (URDF, scipy "xyz");
#                                 # pi about x: the face looks up when the gripper points down
#   The whole plate (printed square + quiet zone) is drawn, not the gripper; a plate seen from behind is
#   not drawn. See arm_alignment.yaml.

lighting:
  preset: natural            # natural | lighting (= extra_light); keys below override the preset
  # gain: 0.85               # preset natural: 0.85; lighting: 1.10
  # offset: 0.0              # [DN] natural 0; lighting 8
  # gradient: [0.12, -0.08]  # relative gain change centre -> right edge, centre -> bottom edge
  # vignetting: 0.15         # relative gain lost in the corners
  # spot: {u: 0.62, v: 0.38, radius: 0.25, strength: 0.30}  # highlight (lighting preset)

# hand: {pixel: [u, v] | over_object: NAME, pixel_offset: [du, dv], scale: 1.0, rotation: 0.0,
#        withdraw: on_motion, withdraw_after_s: 1.0}
#   withdraw: on_motion (default: the operator takes the hand away withdraw_after_s [s] after the
#   robot first moves, dualgrasp.sim.operator) or never (the cut-out stays at its pixel in every frame)

# Fig. 7(a): approximate target positions (centre and four around it), each without
# ("straight", yaw -90 deg) and with ("deflected", yaw -90 deg +/- 20 deg) deflection.
variants:
  p1_straight:  {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.62, y: 0.12, yaw: -1.5708}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
  p2_straight:  {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.70, y: 0.20, yaw: -1.5708}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
  p3_straight:  {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.70, y: 0.04, yaw: -1.5708}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
  p4_straight:  {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.55, y: 0.20, yaw: -1.5708}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
  p5_straight:  {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.55, y: 0.04, yaw: -1.5708}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
  p1_deflected: {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.62, y: 0.12, yaw: -1.2217}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
  p2_deflected: {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.70, y: 0.20, yaw: -1.9199}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
  p3_deflected: {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.70, y: 0.04, yaw: -1.2217}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
  p4_deflected: {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.55, y: 0.20, yaw: -1.9199}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
  p5_deflected: {objects: [{name: bar, length: 0.30, width: 0.08, height: 0.04, pose: {x: 0.55, y: 0.04, yaw: -1.2217}, ends: [{marker: {id: 0, size: 0.05}}, {marker: {id: 1, size: 0.05}}]}]}
