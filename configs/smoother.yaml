# The factor-graph smoother (fgloc.graph).  Every key is read strictly by
# fgloc/graph/config.py (unknown keys are rejected); the dataclass defaults equal this file.
smoother:
  measurement:
    # thesis: diagonal RAE noise, sigma_R^2 = C R^4 and constant angle sigmas (eq. 4.33-4.34)
    # propagated: each detection's covariance from the corner pixel noise through PnP into
    #   RAE, full 3x3 (first order: sigma^2 (J^T J)^-1 of the 12-corner reprojection)
    # corners: the 12 corner pixels of every detection as reprojection factors (each at its row's
    #   time; the lens refinable)
    # auto: corners when detections.csv has the corner columns, else propagated
    model: auto
    pixel_sigma: 0.5         # px, 1 sigma; used when camera.yaml has no pixel_sigma
    thesis:                  # the same values as configs/thesis_sim.yaml ukf.measurement
      range_c: 1.5e-8        # eq. 4.33 / 5.3
      azimuth_sigma: 1.05e-5   # rad (derive_noise.py: what 0.0465 px gives through PnP)
      elevation_sigma: 1.21e-5 # rad

  robust:
    kernel: cauchy           # huber | cauchy | none, on landmark factors
    k: 3.0                   # kernel threshold on the whitened residual norm ("down-weighted" above it)
    gate_probability: 0.9999 # chi-square gate (dof 3 for RAE, 24 for corners): 21.1 for dof 3
    gate_iterations: 2       # batch: re-solves after rejecting; 0 disables the gate

  motion:
    velocity_sigma: [0.05, 0.05, 0.05]   # m/s per L axis (the M8N's 0.05 m/s, thesis 3.3.1)
    # samples: white noise on each telemetry sample through the integral's trapezoid weights;
    # interval: sigma_v * delta per frame interval (eq. 4.17)
    velocity_noise: samples
    attitude_sigma: [0.00328, 0.00503, 0.00415]  # rad, autopilot yaw, pitch, roll (thesis_sim.yaml)
    min_position_sigma: 1.0e-4   # m, floor of a velocity-between factor's sigma
    max_gap: 1.0             # s, longest telemetry gap a frame interval may span
    gap_policy: error        # error | inflate (adds gap_velocity_sigma * gap to the sigma, counted)
    gap_velocity_sigma: 1.0  # m/s

  o_la:                      # weak prior at the initial value found from the data:
    prior_sigma: 0.1         # rad (~300x the posterior sigma of the thesis flight; keeps the fixed-lag
                             # smoother steady while one landmark alone leaves O_LA unobservable)
    unobserved_prior_sigma: 3.0  # rad, when the initialisation could not see O_LA

  calibration:               # the constants of a real flight, estimated from the flight itself
    enabled: true            # false (fgloc smooth --no-calibration): declared offset, nominal mounting,
                             # global shutter, the map as given
    time_offset:             # camera - telemetry clock offset (spec section 1), variable T(0)
      estimate: true
      search_range: 2.0      # s either side of flight.yaml's time_offset: coarse search, vision attitude
                             # against telemetry attitude (thesis section 3: GPS latency up to 0.1 s;
                             # an undeclared camera clock can be off by far more)
      search_step: 0.005     # s
      prior_sigma: 0.05      # s, around the coarse estimate
      rate_window: 0.5       # s either side: the telemetry rate / velocity averaged for a shift's effect
    velocity_latency:        # GPS velocity late relative to the attitude, variable D(0); off: on gentle
      estimate: false        # flights a shift of noisy velocity samples is confounded with their noise
      prior_sigma: 0.1       # s
    misalignment:            # camera misalignment M(0) (spec section 5): mounting error + attitude bias
      estimate: true
      prior_sigma: 0.035     # rad per axis (2 deg)
    intrinsics:              # the lens K(0) (corners model, plumb_bob): camera.yaml's calibration refined
      estimate: true
      # the calibration's own 1-sigma (fgloc calibrate prints it; OpenCV calibrateCamera's
      # stdDeviationsIntrinsics): here a checkerboard calibration of a 5 MP camera, 20-30 views.
      # Never pinned: what the flight cannot see keeps this uncertainty in the poses' covariances
      prior_sigma: [0.5, 0.5, 1.0, 1.0, 0.001, 0.002, 0.0001, 0.0001]   # fx, fy, cx, cy px; k1, k2, p1, p2
    rolling_shutter:         # camera.yaml readout_time: each point at its row's time (spec section 1)
      model: true
      estimate_readout: false
      readout_prior_sigma: 0.01  # s, around camera.yaml's readout_time when estimated
      rae_row: centroid      # centroid | corner0: the row whose time an RAE point takes
      interpolation: quartic # quartic | cubic | quadratic: the pose over a row's delay follows the polynomial through
                             # frame k and the estimated poses of k-2, k-1, k+1, k+2 (quartic), k-1, k+1, k+2 (cubic) or
                             # k-1, k+1 (quadratic); a turning flight at 5 frames/s needs more than the quadratic, and
                             # the symmetric quartic averages the neighbours' noise best
      body_rate: poses       # poses | telemetry | auto: what turns the pose over a row's delay: the polynomial
                             # through the neighbour poses' rotations (more accurate than a logged gyro's
                             # p, q, r at a few mrad/s of noise), the telemetry's p, q, r, or auto (those
                             # when the telemetry has them)
    observability: 0.5       # posterior / prior sigma above this: not observed, stays at its prior (warned)

  refinement:
    enabled: auto            # auto: whenever calibration is on and landmarks.yaml has placement_sigma
    placement_sigma: 0.005   # m, when landmarks.yaml has none
    yaw_sigma: 0.01          # rad, each sheet's yaw (corners model)

  fixed_lag:
    lag: 2.0                 # s
    relinearize_threshold: 0.001
    relinearize_skip: 1
    first_pose_sigma: 10.0   # m / rad, weak prior on the first pose
    gate_prediction_sigma: 0.05  # m, position uncertainty of a new frame's initial pose for the gate
    gate_prediction_rotation_sigma: 0.01  # rad, its rotation uncertainty (the autopilot attitude's few mrad)
    interpolation: quadratic # the rolling shutter's interpolation in the window (calibration.rolling_shutter): the
                             # quadratic needs only the next frame (detections go in one frame late, small cliques)
    calibration: prior       # an earlier (batch) run's constants: prior (variables, that run's posterior as their
                             # prior: their uncertainty reaches the poses) | fixed (held at its values)

  optimizer:                 # batch Levenberg-Marquardt (GTSAM's algorithm and parameters either way)
    # python: GTSAM's LM loop driven from Python over GTSAM's own linearisation of the graph,
    #   the factors answering from one vectorised evaluation (fgloc.graph.evaluator);
    #   gtsam: gtsam.LevenbergMarquardtOptimizer, each CustomFactor called from C++, several
    #   times slower per call (bench_smoother_speed.py --compare-backends prints both).  Same
    #   iterations, solution and covariances (a test checks).
    backend: python
    max_iterations: 100
    relative_error_tol: 1.0e-4   # a relative decrease of the cost below this stops
    absolute_error_tol: 1.0e-6
    lambda_initial: 1.0e-5     # damping lambda I; x factor on a rejected step, / factor on an accepted one
    lambda_factor: 10.0
    lambda_upper_bound: 1.0e+5  # LM gives up when lambda reaches this (GTSAM's default)

  initialisation:
    cluster_radius: 0.25     # m, per-detection position hypotheses closer than this agree
    window: 3.0              # s of neighbouring frames voting for the dead-reckoning offset
    ola_grid_step: 0.02      # rad, O_LA grid search step (then golden-section refinement)
    pair_window: 1.0         # s, detections of different landmarks this close in time vote on O_LA in pairs
    max_pairs: 20000         # at most this many pairs (a fixed-seed random subset)
    vision_max_detections: 200  # PnP solves for the vision-yaw O_LA when no pair sees it
    fallback_neighbours: 5   # count; a frame with no detection within window uses the nearest one and this many each side
    reidentify: true         # a detection whose landmark, seen from its frame's position, lies within cluster_radius of
                             # exactly one other landmark takes that id (a misread id circle; counted, warned)
