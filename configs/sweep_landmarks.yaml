# How many landmarks, how far apart?  (thesis section 7.1: spacing "determined by the field of
# view ... so that three or more landmarks are visible at an altitude of roughly three meters".)
# The staggered pattern at several spacings and altitudes, 11 sheets, perfectly placed (so the
# answer is the geometry's alone; a run that never sees three sheets fails the UKF's start rule
# and counts as not meeting any threshold).
# `fgloc plan` gives the geometric answer; this sweep gives the accuracy answer.
sweep:
  name: landmarks
  base: thesis_sim.yaml
  smoother: smoother.yaml
  seed: 0
  seeds: 6
  common_random_numbers: true
  estimators: [ukf, smoother-batch]
  ukf_noise: scaled
  fixed:
    n_landmarks: 11
  grid:
    altitude: [2.0, 3.0, 4.0]              # m
    spacing: [0.5, 0.75, 1.0, 1.25, 1.5, 2.0]   # m between even ids (odd ids half way, 1 m to the side)
  headlines:
    - metric: rmse_3d
      threshold: 0.01
      parameter: spacing
      goal: max
      text: "{estimator} ({cell}): to stay under {threshold}, space the landmarks at most {value} apart"
    - metric: rmse_3d
      threshold: 0.005
      parameter: spacing
      goal: max
      text: "{estimator} ({cell}): to stay under {threshold}, at most {value} apart"
  plot_metrics: [rmse_3d, orientation_deg_mean, frames_with_landmarks, nees_mean]
