# Autopilot-log import (fgloc import-telemetry, and flight folders holding telemetry.tlog /
# telemetry.bin).  Read by fgloc.telemetry.load_telemetry_config; every key is optional and
# these values equal the built-in defaults.
telemetry:
  # Which message feeds which quantity, first choice first.  Names that a log does not hold
  # (or that belong to the other log kind) are skipped; the first one with >= 2 valid
  # samples is used alone (sources are never mixed).
  #   tlog:      ATTITUDE, ATTITUDE_QUATERNION | LOCAL_POSITION_NED, GLOBAL_POSITION_INT
  #   DataFlash: ATT, AHR2                     | XKF1 (EKF3), NKF1 (EKF2), GPS
  attitude: [ATTITUDE, ATTITUDE_QUATERNION, ATT, AHR2]
  velocity: [LOCAL_POSITION_NED, GLOBAL_POSITION_INT, XKF1, NKF1, GPS]
  heading: [GLOBAL_POSITION_INT]          # DataFlash has no heading apart from ATT.Yaw
  position: [GLOBAL_POSITION_INT, POS, GPS]
  camera: [CAMERA_FEEDBACK, CAMERA_TRIGGER, CAM, TRIG]
  rates: [ATTITUDE, IMU, RATE]            # body rates p, q, r (FRD): tlog ATTITUDE *speed, DataFlash IMU Gyr / RATE
  ekf_core: null          # XKF1/NKF1 core; null = follow the primary core (XKF4/NKF4 PI)
  gps_instance: 0         # DataFlash GPS instance (field I)
  gps_min_status: 3       # DataFlash GPS fix type needed: 3 = 3-D fix
  gps_leap_seconds: 18    # GPS - UTC, for Unix time from GPS week/ms
  max_gap: 1.0            # s: longer row spacing is a reported gap; velocity is not bridged across it
  reboot_min_span: 2.0    # s: see split_boots - tells a reboot from late packets
  max_speed: 150.0        # m/s: faster velocity components are implausible, dropped and counted
  max_angular_rate: 20.0  # rad/s: an attitude sample leaving its neighbours faster and coming back is damage
  max_acceleration: 50.0  # m/s^2: the same for velocity samples (about 5 g; multi-rotors stay below 3 g)
  system_id: null         # tlog: vehicle system id; null = the one sending the most attitude
