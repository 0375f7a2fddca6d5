# A real flight's error sources (fgloc.sim.World), each with a realistic 1-sigma or value and
# where the figure comes from.  `fgloc simulate OUT --world real`.  Set any value to 0 (or
# null) to switch that source off; a copy of this file with edited values is a world FILE.
# Every draw comes from the simulation seed, one random stream per source.  The truth of each
# constant goes into the simulated folder's truth.yaml (`calibration:`), never into the files
# an estimator reads.
world:
  name: real
  # Camera-telemetry clock offset, s: a frame stamped t is taken at telemetry time
  # t + time_offset; flight.yaml declares none.  Thesis section 3.3.1: the M8N GPS at 10 Hz
  # has "a maximum expected latency of 0.1 seconds", plus the camera's own capture delay.
  time_offset: 0.12
  # GPS velocity reported late relative to the attitude, s: v_reported(t) = v_true(t - latency).
  # The receiver's velocity solution is tens of ms older than the IMU attitude it is logged
  # with (common practice); here half of the thesis's 0.1 s bound (section 3.3.1).
  velocity_latency: 0.05
  # Landmark placement, true map != landmarks.yaml (which declares placement_sigma of the
  # same size).  Thesis section 6.5 assumed a placement error of 5 mm harmless; a tape-measured
  # sheet lands within a few mm and a few tenths of a degree of its mark.
  placement_sigma: 0.004                # m, X and Y
  placement_yaw_sigma: 0.005236         # rad (0.3 deg)
  # Camera mount misalignment |mu|, rad (direction drawn per seed): R_bc_true = R_bc Exp(mu).
  # A 3-D printed or hand-fitted camera bracket: 0.6 deg (common practice; the thesis mounts
  # the Raspicam by hand, section 3.3.3, and states no mounting accuracy).
  mount_error: 0.010472
  # Autopilot attitude bias beta, rad per FLU body axis (1 sigma): R_L_B_reported =
  # R_L_B_true Exp(beta).  An EKF attitude's residual bias after level calibration and
  # compass fusion: a few tenths of a degree (the thesis's compass is 0.3 deg, section 3.3.1).
  attitude_bias_sigma: 0.005236
  # Slow drift of beta (off here): random walk (rad/sqrt(s)) and/or a sinusoid (rad, period s).
  attitude_drift_sigma: 0.0
  attitude_drift_amplitude: 0.0
  attitude_drift_period: 120.0
  # Rolling shutter, s from row 0 to the last row (camera.yaml readout_time).  Thesis section
  # 3.3.3: the Raspicam's OV5647 "implements a rolling shutter"; its full 2592 x 1944 frame
  # runs at 15 frames/s at most (OV5647 datasheet), so the rows take under 1/15 s to read:
  # about 0.05 s.
  readout_time: 0.05
  # Exposure, s (camera.yaml exposure_time): the Raspicam's auto-exposure in daylight, a few
  # ms.  The renderer integrates each row over it (motion blur); centred on the row time it
  # moves no corner in the detections-only simulation.
  exposure_time: 0.004
  # The true lens minus camera.yaml's calibration: the 1-sigma a checkerboard calibration
  # (OpenCV calibrateCamera, 20-30 views, `fgloc calibrate`) reports for a 5 MP camera.
  lens:
    K_sigma: [0.5, 0.5, 1.0, 1.0]                     # fx, fy, cx, cy, px
    dist_sigma: [0.001, 0.002, 0.0001, 0.0001, 0.0]   # k1, k2, p1, p2, k3
  # Corner noise, px (1 sigma per coordinate), also what camera.yaml's pixel_sigma states.
  # Measured by evaluation/measure_corner_noise.py: the fgloc detector on full-resolution
  # frames rendered in this world (rolling shutter row by row, 4 ms exposure blur, optical blur
  # 0.7 px, sensor noise 2 gray levels, render.yaml) against the renderer's truth corners:
  # per-coordinate RMS 0.019 and 0.020 px (seeds 0 and 1, 16 frames, ~620 corners each; larger
  # axis 0.021 px), rounded up.  Far below the 0.5 px often assumed: the rendered frames lack
  # a real lens's defocus, chromatic and compression artefacts, so this is a best case.
  pixel_sigma: 0.025
  # What camera.yaml's pixel_sigma states, px: the reprojection RMS a checkerboard calibration
  # of this camera reports, which holds the lens model's own error as well as the corners'
  # noise (what a user writes there).  The lens error above moves corners near the image edge
  # by 0.1-0.3 px (k1 0.001 at r = 0.5: 0.3 px), so a calibration of it cannot report less
  # than about 0.1 px; OpenCV's own sample calibration reports 0.41 px (fgloc calibrate on
  # the 13 photos of its tutorial, VGA).
  declared_pixel_sigma: 0.1
  # Gyro noise of the body rates p, q, r in telemetry.csv, rad/s (1 sigma per sample): an
  # MPU-6000/ICM-20602 class gyro after the autopilot's low-pass filter (datasheet noise
  # density ~0.005 deg/s/sqrt(Hz) raw; logged rates carry vibration, ~0.005 rad/s).
  gyro_sigma: 0.005
  # groundtruth_rtk.csv beside the exact groundtruth.csv: an RTK receiver's view of the path.
  # Thesis section 7, Table 7.2: the Piksi DGPS static 1-sigma 1.1 / 1.1 / 3.2 cm
  # (north, east, down; here L x, y, z).  A slow correlated part may be added.
  reference:
    sigma: [0.011, 0.011, 0.032]
    correlated_sigma: [0.0, 0.0, 0.0]
    correlation_time: 30.0
