# Error profile "harsh": a badly kept Baxter on an unsynchronised network, to find what breaks
# first. Each value is the baxter.yaml size made worse (sources there); every value here is an
# estimate unless said otherwise. Keys and units: see ideal.yaml.

seed: 0

kinematics:
  mount_xyz_mean_m: [-0.0010, 0.0004, -0.0105]   # captured URDFs vs the generic xacro (the robot used with the generic URDF)
  mount_xyz_sd_m: [0.002, 0.002, 0.003]          # estimate (about twice the captured spread)
  mount_rpy_mean_rad: [0.0, 0.0, 0.0]            # captured URDFs: means within sd/2, taken as 0
  mount_rpy_sd_rad: [0.025, 0.015, 0.010]        # estimate (the largest captured arm: 1.41 deg)
  joint_zero_offset_sd_rad: 0.005                # estimate (0.3 deg: months without calibration)
  camera_xyz_sd_m: [0.003, 0.003, 0.003]         # estimate
  camera_rpy_sd_rad: [0.026, 0.026, 0.026]       # estimate (1.5 deg)

joints:
  lag_time_constant_s: 0.15                      # estimate
  acceleration_limit_rad_s2: 2.0                 # estimate (still above grasp.yaml's planned 1.5)
  gravity_model_error: 0.2                       # estimate (tare overdue)
  payload_kg: 1.0                                # estimate (a 2 kg object between two arms; Baxter's payload: 5 lb, Machine Design 2012)
  servo_stiffness_nm_per_rad: [1000.0, 1000.0, 1000.0, 1000.0, 300.0, 300.0, 300.0]  # estimate (as baxter.yaml)
  max_steady_state_error_rad: 0.0175             # estimate (1 deg: beyond the JTAS's tested 0.5 deg, bi PR #11)

compliance:
  arm_m_per_n: 1.0e-4                            # estimate (stiff arms: the pads take a larger share)
  pads_m_per_n: 1.0e-4                           # estimate (as baxter.yaml)

gripper:
  pad_compression_mean_m: 0.002                  # estimate
  pad_compression_sd_m: 0.0006                   # estimate
  position_noise_sd_pct: 2.0                     # estimate (within the SDK dead zone 5 %)
  object_shift_close_sd_m: 0.003                 # estimate
  object_shift_open_sd_m: 0.003                  # estimate

clock:
  # "offsets of seconds are reported on unsynced set-ups" (h2r/baxter_h2r_packages #4: users shift
  # their PC clock by the measured offset); values: estimate.
  offset_mean_s: 1.0                             # estimate (robot ahead by about a second)
  offset_sd_s: 0.5                               # estimate
  jitter_sd_s: 0.002                             # estimate
  drift_ppm: 20.0                                # estimate (free-running quartz)

camera:
  latency_mean_s: 0.2                            # estimate
  latency_sd_s: 0.05                             # estimate
  exposure: auto                                 # estimate (as baxter)
  auto_exposure: {target_mean: 110.0, rate: 0.8, jitter: 0.05, min_gain: 0.25, max_gain: 4.0}  # estimate [DN, -, -, -, -]
  exposure_time_s: 0.033                         # estimate [s] (one frame at 30 fps)
  motion_blur: true                              # estimate
