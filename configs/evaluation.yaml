# Evaluation and report settings (fgloc evaluate, fgloc report).  Defaults of
# fgloc.evaluation.settings.EvaluationConfig equal these values.

# fgloc evaluate REF EST: nearest-time association as evo_ape (--max-dt overrides).
max_dt: 0.01
align: none            # none | se3 | sim3 | yaw
# Relative error (RPE) over this distance along the estimate's path, metres.
relative_delta: 1.0
relative_unit: m       # m | s | frames

# Flights: groundtruth.csv is interpolated at the camera frame times; each frame time must lie
# between two groundtruth samples no further than this (seconds).
flight_max_dt: 0.1
sigma_k: 3.0           # bands and ellipses at k sigma (the thesis uses 3)
ellipse_every: 3       # draw an ellipse at every k-th frame (thesis Fig. 7.3: every third)
nees_confidence: 0.95  # two-sided chi-square band for NEES
residual_flag_sigma: 3.0   # flag a landmark whose RMS normalised offset from the map exceeds this
residual_min_scale: 0.001  # m, floor of the robust spread that normalises the offsets
figure_dpi: 110
