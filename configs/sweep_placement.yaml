# How accurately must the landmarks be placed?  (thesis section 7.1: "the exact effect of
# landmark placement accuracy ... is unknown"; the thesis measured < 0.5 cm.)
# The true sheets are moved by N(0, sigma^2) in X_L and Y_L; the map the estimators get stays
# nominal (landmarks.yaml declares placement_sigma = sigma, which the smoother's landmark
# refinement uses as its prior).  Errors are scored in the nominal L frame.
sweep:
  name: placement
  base: thesis_sim.yaml          # the thesis flight, camera and UKF (simulation: + ukf:)
  smoother: smoother.yaml
  seed: 0
  seeds: 10                      # per cell; `fgloc sweep ... --seeds 3` for a quick look
  common_random_numbers: true    # replicate r: the same unit placement draws, scaled by sigma
  estimators: [ukf, smoother-batch, smoother-fixed-lag]
  ukf_noise: scaled              # the thesis camera here, so the thesis's Rm unchanged
  fixed: {}
  grid:
    placement_sigma: [0.0, 0.00025, 0.0005, 0.001, 0.002, 0.005, 0.01]   # m, 1 sigma per axis
    refinement: [false, true]    # smoother only: landmarks as variables with placement priors
  headlines:
    - metric: rmse_3d
      threshold: 0.01            # 1 cm 3-D RMSE over the frames with landmarks in view
      parameter: placement_sigma
      goal: max
      text: "{estimator} ({cell}): to stay under {threshold} with the thesis camera, landmarks must be placed within {value} (1 sigma per axis)"
    - metric: rmse_3d
      threshold: 0.005
      parameter: placement_sigma
      goal: max
      text: "{estimator} ({cell}): to stay under {threshold}, within {value}"
  plot_metrics: [rmse_3d, mae_x, mae_y, mae_z, orientation_deg_mean, nees_mean]
