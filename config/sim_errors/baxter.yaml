# Error profile "baxter": the sizes found for a real Baxter (SDK 1.2.0), each with its source or
# the word "estimate". Sources: notes/sdk_facts.md (bi = RethinkRobotics/baxter_interface, bc =
# RethinkRobotics/baxter_common); "captured URDFs" = the two real robots' URDFs in
# RethinkRobotics/baxter_pykdl scripts/baxter_urdf.xml and Anto09/baxter_custom_ikfast
# baxter_urdf.xml (4 arms) against bc baxter_base.urdf.xacro (generic). Keys and units: see ideal.yaml.

seed: 0

kinematics:
  # A real Baxter serves its OWN URDF on /robot_description, with the mounts measured at manufacture
  # (launch/robot_description.launch; notes section 6), and the controllers, IK and tf use that one.
  # So what the true arm differs by is the residual of that measurement, not the robot-to-robot
  # spread. That spread, for scale: the 4 captured arms differ from the generic xacro by 8.9-12.1 mm
  # (dz -8.9 .. -11.9 mm on all four: mean -1.0, 0.4, -10.5 mm, sd 0.8, 1.0, 1.3 mm) and 0.37-1.41
  # deg (rpy sd 0.018, 0.0075, 0.0049 rad). The measurement's own accuracy is NOT FOUND; the values
  # below are about the captured spread's size in position and a fifth of it in angle. A robot whose
  # /robot_description is the generic URDF (someone loaded robot_description.launch over the
  # robot's) is the "harsh" profile's mount error.
  mount_xyz_mean_m: [0.0, 0.0, 0.0]              # estimate (a measured mount has no known bias)
  mount_xyz_sd_m: [0.001, 0.001, 0.001]          # estimate (about the captured spread's sd)
  mount_rpy_mean_rad: [0.0, 0.0, 0.0]            # estimate (a measured mount has no known bias)
  mount_rpy_sd_rad: [0.0035, 0.0035, 0.0035]     # estimate (0.2 deg; the captured spread: 0.28-1.0 deg sd)
  # encoder zeros drift between calibrations (Rethink: tare weekly, calibrate monthly; jsk_apc
  # #2219: "this calibrates torque sensor and spring, not joint states"); size not published.
  joint_zero_offset_sd_rad: 0.0017               # estimate (0.1 deg)
  # the hand camera is at the same nominal pose in every URDF (bc baxter_base.urdf.xacro 962-966):
  # nobody calibrates it per robot; no tolerance published. 1 deg there is ~9 mm at 0.5 m.
  camera_xyz_sd_m: [0.001, 0.001, 0.001]         # estimate
  camera_rpy_sd_rad: [0.0087, 0.0087, 0.0087]    # estimate (0.5 deg)

joints:
  lag_time_constant_s: 0.05                      # estimate (bi JTAS position_w_id has inverse-dynamics feed-forward: small lag)
  acceleration_limit_rad_s2: 4.0                 # estimate (no limit published; above grasp.yaml's planned 1.5)
  gravity_model_error: 0.05                      # estimate (gravity compensation tared weekly: bt tare.py tuneGravitySpring)
  payload_kg: 0.15                               # estimate (half of a ~0.3 kg bar per arm); jsk_robot #738: a heavy load makes the arm sag
  servo_stiffness_nm_per_rad: [1000.0, 1000.0, 1000.0, 1000.0, 300.0, 300.0, 300.0]  # estimate (s1 sags ~0.2-0.25 deg at 50-56 N m of arm torque)
  max_steady_state_error_rad: 0.008              # bi PR #11: JTAS "tested to allow for < 0.5 degrees/joint accuracy" (0.46 deg, below settings.JOINT_ANGLE_TOLERANCE 0.008726646)

compliance:
  arm_m_per_n: 6.7e-4                            # estimate (~1500 N/m at the tip of a series-elastic arm)
  pads_m_per_n: 1.0e-4                           # estimate (4 mm of pad stretch, world stretch_tolerance, at ~40 N)

gripper:
  # pad compliance and position resolution: NOT FOUND (notes section 3)
  pad_compression_mean_m: 0.001                  # estimate
  pad_compression_sd_m: 0.0003                   # estimate
  position_noise_sd_pct: 0.5                     # estimate (bounded by the SDK dead zone 5 %, bi gripper.py valid_parameters)
  object_shift_close_sd_m: 0.001                 # estimate
  object_shift_open_sd_m: 0.001                  # estimate (the paper: the rubber pads' elasticity when the gripper opens)

clock:
  # the robot runs NTP and the workstation should sync to it (Rethink wiki Time and NTP); offsets
  # measured: NOT FOUND. Synced on a LAN: milliseconds.
  offset_mean_s: 0.0                             # estimate
  offset_sd_s: 0.005                             # estimate
  jitter_sd_s: 0.0005                            # estimate (one real joint_states interval: 10.0006 ms, notes section 4)
  drift_ppm: 0.0                                 # estimate (NTP-disciplined)

camera:
  latency_mean_s: 0.08                           # estimate (NOT FOUND, notes section 1.4; USB camera at 20-30 fps)
  latency_sd_s: 0.01                             # estimate
  # opened as baxter_interface CameraController leaves it: exposure and gain -1 = automatic
  # (docs baxter-sdk-facts.md section 4, "-1 = auto"); the trial runner opens no fixed values.
  exposure: auto                                 # bi camera.py CONTROL_AUTO (-1); a fixed gain here switches it off
  # the auto-exposure controller (camera firmware): NOT FOUND. target_mean [DN] (mid-grey metering),
  # rate (share of the log error corrected per frame), jitter (metering noise per frame, sd), gain limits
  auto_exposure: {target_mean: 110.0, rate: 0.5, jitter: 0.02, min_gain: 0.25, max_gain: 4.0}  # estimate [DN, -, -, -, -]
  exposure_time_s: 0.02                          # estimate [s] (NOT FOUND; indoor light at 20-30 fps: 10-33 ms)
  motion_blur: true                              # estimate: on (a camera on a moving arm smears; issue 15 item 3)
