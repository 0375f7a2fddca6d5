# The thesis UKF AS IMPLEMENTED (a preset): configs/thesis_sim.yaml (same world, same noise)
# with the thesis defects that reproduce its Table 6.2 best, found by measurement over 10 seeds
# (evaluation/thesis_defects.py): the autopilot attitude taken one frame (0.2 s) late and
# eq. 4.13 literally (velocity: frame).  It gives X / Y within 1.3x / 1.0x of Table 6.2 and its
# Y > X pattern; yaw matches, pitch and roll come out 2-4x larger; Z stays ~8x below the
# thesis's 5 cm, which nothing the thesis states explains.  The other switches: sigma points
# reused alone gives Table 6.2's orientation column but X / Y 0.7x / 0.2x; the eq. 4.26
# azimuth alone changes nothing (the filter's sigma stays far below where it bites) and is
# catastrophic (metres) with any defect that widens the sigma.
# `simulation:` -> fgloc.sim.SimConfig (every value here equals the dataclass default);
# `ukf:` -> the reference UKF (ukf_baseline); its process/measurement noise values are derived
# below; other `ukf:` keys belong to the UKF.

simulation:
  name: thesis-as-implemented
  frame_rate: 5.0            # Hz, the thesis's data acquisition rate (sections 4.2, 6.4)
  duration: null             # s; null = the trajectory's own length (33 s for the thesis flight)
  o_la: 0.3                  # true landmark alignment angle, rad (not stated in the thesis)
  time_offset: 0.0           # camera - telemetry clock offset, s (frame stamped t taken at t + offset)

  layout:                    # spec section 3 / thesis Figure 7.1
    kind: thesis             # thesis | sparse | grid | file
    n_landmarks: 15
    spacing: 1.0             # m along Y_L between even ids
    lateral_offset: 1.0      # m, X_L of the odd ids
    grid_columns: 3          # grid layout only
    path: null               # landmarks.yaml, for kind: file (relative to this file)
    square_size: 0.07
    squares: [4, 5]
    id_bits: 4
    placement_error_sigma: 0.0   # true X/Y placement error, m (thesis measured < 0.005); map stays nominal
    placement_yaw_sigma: 0.0     # true yaw placement error, rad

  trajectory:                # thesis section 6.4: climb to 3 m, snake over the staggered landmarks
    kind: snake              # snake | lawnmower | hover
    altitude: 3.0            # m
    start_altitude: 0.3      # m, the camera on the landing gear at t = 0
    speed: 0.5               # m/s cruise ("slow and smooth", section 4.2)
    amplitude: 0.5           # m, lateral weave
    wavelength: 5.0          # m along track (faded in / out over half of it)
    climb_time: 8.0          # s (forward flight starts at 3/4 of the climb)
    accel_time: 3.0          # s, speed ramps (C3 septic smoothstep)
    margin: 1.5              # m before the first / past the last sheet
    tail_time: 3.0           # s of hover at the end, no landmark in view
    lane_spacing: 1.0        # m, lawnmower only
    hover_time: 20.0         # s, hover only
    hover_radius: 0.2        # m, hover only

  camera:                    # Raspicam v1.3 (thesis section 3.3.3)
    image_size: [2592, 1944]
    focal_length_mm: 3.6
    pixel_size_um: 1.4       # f = 3.6 mm / 1.4 um = 2571.4 px; 53 x 41 deg field of view
    resolution_scale: 1.0    # same field of view, image size and f scaled
    # "very little distortion" (3.3.3); a mild barrel so the distortion path is exercised
    dist: [-0.03, 0.02, 0.0, 0.0, 0.0]
    R_body_camera: [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
    t_body_camera: [0.0, 0.0, 0.0]

  telemetry:                 # thesis section 4.2.1 (values not stated there; derived below)
    rate: 10.0               # Hz (the M8N's maximum, section 3.3.1), not aligned with frames
    start_offset: 0.437      # s, first sample before the first frame
    # N, E, D in m/s: the M8N velocity accuracy, 0.05 m/s (section 3.3.1)
    velocity_sigma: [0.05, 0.05, 0.05]
    # roll, pitch, yaw in rad.  The thesis states only the orientation errors its noise
    # produced (Table 6.2 = Table 7.1: yaw 0.15, pitch 0.23, roll 0.19 deg mean absolute);
    # its attitude is the autopilot's (eq. 4.14), and a zero-mean Gaussian has
    # E|e| = sigma sqrt(2/pi), so sigma = mean * sqrt(pi/2): 0.238, 0.288, 0.188 deg.
    attitude_sigma: [0.00415, 0.00503, 0.00328]

  detection:                 # thesis section 5.3
    # Corner noise chosen so the PnP range noise matches the thesis's C = 1.5e-8
    # (sigma_R^2 = C R^4, eq. 4.33 / 5.3) averaged over 1-3 m, as evaluation/derive_noise.py
    # derives: a camera straight above one board at 1, 1.5, 2, 2.5, 3 m, 4000 Monte Carlo
    # samples each through this projection + PnP; C is proportional to pixel_sigma^2, so
    # pixel_sigma = 0.05 * sqrt(1.5e-8 / 1.735e-8) = 0.0465 px; re-measured with fresh
    # samples: C = 1.43e-8 .. 1.55e-8 (mean 1.49e-8, 8 % spread; the thesis saw ~10 %),
    # sigma_R = 0.12 mm at 1 m, 1.12 mm at 3 m.  (A stationary camera's frame-to-frame
    # sub-pixel corner jitter — what the thesis measured — not a detector's total error.)
    # In the simulated thesis flight (landmarks off-axis at 3.0-3.4 m, body tilted) the PnP
    # range error is 0.67 of sqrt(C) R^2 (the model is conservative there), azimuth 1.02 and
    # elevation 0.86 of the sigmas below; range and angle errors correlate (r = -0.34),
    # which the thesis's diagonal Rm (eq. 4.34) ignores.
    pixel_sigma: 0.0465
    pnp_method: iterative    # IPPE start + Levenberg-Marquardt (ML pose); or ippe
    min_depth: 0.1           # m
    border_px: 0.0           # the whole sheet inside the image (undistorted pinhole geometry)

ukf:
  # --- the filter (thesis Table 6.1, section 6.3; keys owned by ukf_baseline/config.py)
  alpha: 1.08                # sigma-point scaling (section 6.3): lambda = alpha^2 (n + kappa) - n = 1.1648
  beta: 2.0
  kappa: 0.0                 # 2n + 1 = 15 sigma points
  min_landmarks_to_start: 3  # start at the first frame with >= 3 landmarks (section 6.3)
  initial_covariance:        # prior at the start pose (eq. 6.38, Fig. 6.7), before that frame's updates:
    inflation: 2.0           # x the propagated attitude + measurement noise of that pose (sigma factor)
    min_position_sigma: 0.001  # m, floors
    min_o_la_sigma: 0.001      # rad
  velocity: frame            # PRESET: eq. 4.13 literally, delta * v(t_k) (thesis_sim.yaml: interval_mean)
  innovation_gate: null      # no outlier gating, as in the thesis (e.g. 16.27 = chi2(3) 99.9 %; fgloc ukf --gate)
  nis_window: 20             # warn when the mean NIS of 20 updates leaves its chi2(60)/20 99.9 % band
  nis_warn_factor: 3.0       #   by more than this factor (a warning, not a change of the estimate)
  defects:                   # what the thesis's implementation most likely did; all off = the thesis as stated
    azimuth_eq_4_26: false   # azimuth as eq. 4.26 literally (no quadrant: jumps by pi below the camera)
    reuse_sigma_points: false  # first update of each frame reuses g's sigma points (no eq. 6.25 re-draw, Qp lost)
    attitude_lag_frames: 1   # autopilot attitude (eq. 4.14) taken this many frames late
  # --- noise (derived by the simulator's helper; evaluation/derive_noise.py)
  process:                   # eq. 4.17-4.20; the same noise the simulator adds (section 6.4)
    velocity_sigma: [0.05, 0.05, 0.05]        # m/s per L axis (0.05 m/s in N, E, D)
    attitude_sigma: [0.00328, 0.00503, 0.00415]  # yaw, pitch, roll of R_L_B, rad (telemetry's, reordered)
    o_la_sigma: 0.0          # O_LA is a constant
  measurement:               # eq. 4.33-4.34
    range_c: 1.5e-8          # thesis eq. 5.3
    # Constant angle sigmas (eq. 4.34; not stated in the thesis): what the same pixel noise
    # gives through PnP: body-frame RAE of corner 0, mean over 1-3 m (derive_noise.py);
    # constant within 3 % over 1-3 m, as the thesis expected (section 5.4).
    # 1.05e-5 rad = 0.0006 deg, 1.21e-5 rad = 0.0007 deg.
    azimuth_sigma: 1.05e-5
    elevation_sigma: 1.21e-5
