# A tiny sweep for tests and a first look (seconds): two placement errors x two seeds on a
# 10 s piece of the thesis flight, UKF and batch smoother.  Keys: fgloc/sweep/spec.py SweepConfig.
sweep:
  name: tiny
  base: thesis_sim.yaml        # simulation: + ukf: sections
  smoother: smoother.yaml      # smoother: section
  seed: 0
  seeds: 2
  common_random_numbers: true
  estimators: [ukf, smoother-batch]
  ukf_noise: scaled
  fixed:
    duration: 14.0             # s: the climb and the first landmarks
  grid:
    placement_sigma: [0.0, 0.002]   # m
  headlines:
    - metric: rmse_3d
      threshold: 0.01
      parameter: placement_sigma
      goal: max
      text: "{estimator}: to stay under {threshold}, landmarks must be placed within {value}"
  plot_metrics: [rmse_3d]
