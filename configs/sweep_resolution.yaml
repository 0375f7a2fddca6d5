# What does a better camera buy?  (thesis section 8.2, item 1: "a computer vision specific image
# sensor with a higher resolution".)  Same field of view, the image (and focal length in pixels)
# scaled; the corner noise is constant in pixels (thesis section 3.3.3), at the thesis-derived
# 0.0465 px and at 0.3 px (a realistic detector on real images).  The UKF's Rm follows the
# camera (ukf_noise: scaled); the smoother propagates camera.yaml's pixel_sigma itself.
sweep:
  name: resolution
  base: thesis_sim.yaml
  smoother: smoother.yaml
  seed: 0
  seeds: 6
  common_random_numbers: true
  estimators: [ukf, smoother-batch]
  ukf_noise: scaled
  fixed: {}
  grid:
    pixel_sigma: [0.0465, 0.3]                    # px, 1 sigma per corner coordinate
    resolution_scale: [0.125, 0.25, 0.5, 1.0, 2.0]   # x the Raspicam's 2592 x 1944
  headlines:
    - metric: rmse_3d
      threshold: 0.01
      parameter: resolution_scale
      goal: min
      text: "{estimator} ({cell}): to stay under {threshold}, the camera needs at least {value} the Raspicam's resolution"
    - metric: rmse_3d
      threshold: 0.005
      parameter: resolution_scale
      goal: min
      text: "{estimator} ({cell}): to stay under {threshold}, at least {value}"
  plot_metrics: [rmse_3d, orientation_deg_mean, nees_mean]
