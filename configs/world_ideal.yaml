# The ideal world: every error source of a real flight switched off (fgloc.sim.World defaults).
# `fgloc simulate OUT --world ideal` (the default) writes exactly the flight the simulator
# wrote before worlds existed, bit for bit, for the same seed.  See world_real.yaml for what
# each key means and a realistic value.
world:
  name: ideal
  time_offset: 0.0
  velocity_latency: 0.0
  placement_sigma: 0.0
  placement_yaw_sigma: 0.0
  mount_error: 0.0
  attitude_bias_sigma: 0.0
  attitude_drift_sigma: 0.0
  attitude_drift_amplitude: 0.0
  attitude_drift_period: 120.0
  readout_time: 0.0
  exposure_time: null
  lens:
    K_sigma: [0.0, 0.0, 0.0, 0.0]
    dist_sigma: [0.0, 0.0, 0.0, 0.0, 0.0]
  pixel_sigma: null          # null: the simulation config's detection.pixel_sigma
  declared_pixel_sigma: null # null: camera.yaml states pixel_sigma
  gyro_sigma: null           # null: no body-rate columns in telemetry.csv (a v1 file)
  reference: null            # null: no groundtruth_rtk.csv
