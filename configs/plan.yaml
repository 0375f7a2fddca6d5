# `fgloc plan` (fgloc/plan.py PlanConfig; every value equals the dataclass default).
plan:
  min_visible: 3        # landmarks fully in view needed (thesis section 7.1 / 6.3)
  grid_step: 0.05       # m between coverage-map points
  margin: 1.0           # m around the layout's sheets
  yaw_deg: 90.0         # heading of body x from X_L (deg): along +Y_L, as the thesis flight flies
  min_depth: 0.1        # m, the simulator's visibility rule (thesis_sim.yaml detection section)
  border_px: 0.0        # px, the whole sheet inside the image
  lateral_offset: 1.0   # m, X_L of the odd ids in the suggested staggered pattern (Figure 7.1)
  spacing_step: 0.01    # m, candidate spacings...
  spacing_max: 4.0      # m ...up to this
  tilt_deg: 5.0         # the suggestion must hold also rolled / pitched by +-5 deg (wind)
  path_step: 0.2        # s between evaluated samples of a --path (the thesis's 5 Hz frames)
