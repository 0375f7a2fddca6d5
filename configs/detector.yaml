# Landmark detector and images -> detections pipeline (fgloc.vision.detector.DetectorConfig,
# fgloc.vision.pipeline.PipelineConfig); every value here equals the dataclass default.
# Used by `fgloc detect FLIGHT/` and by `fgloc ukf` / `fgloc smooth` on flights with images/.
detector:
  candidate_max_width: 1296  # candidate search on the frame reduced to at most this width, px
  threshold_block: 0.08      # adaptive threshold block, fraction of the reduced width
  threshold_offset: 5.0      # grey levels below the local mean that count as dark
  min_quad_px: 5.0           # smallest black square side on the reduced image, px
  min_square_px: 12.0        # boards with a smaller square side (full resolution) are "too small"
  min_contrast: 30.0         # boards with less white-minus-black grey are "too low contrast"
  max_homography_rms: 1.0    # refined corners further than this (RMS px) from a plane are rejected
  subpix_window: 0.3         # cornerSubPix half-window, fraction of the square side ...
  subpix_window_min: 3       # ... clipped to [min, max] pixels
  subpix_window_max: 21
  border_margin: 4.0         # corners and ID circles must lie this far inside the image, px
  bit_margin: 0.3            # an ID bit must be this fraction of half the contrast from the midpoint
  fallback_chessboard: true  # incomplete candidate clusters get findChessboardCorners on their region
  # candidate quads (reduced image)
  erode_px: 3                # erosion kernel side splitting squares that touch at corners, px
  max_quad_area: 0.25        # largest candidate quad area, fraction of the reduced image area
  quad_approx_eps: [0.03, 0.05, 0.08]  # approxPolyDP tolerances tried in turn, fraction of the perimeter
  quad_area_ratio: [0.8, 1.25]  # allowed quad area / contour area (min, max)
  quad_max_side_ratio: 4.0   # longest / shortest quad side, at most
  # clusters of quads (reduced image)
  link_tolerance: 0.25       # quad vertices link within this fraction of the smaller quad's side ...
  link_gap_px: 3.0           # ... plus this gap the erosion opens at each joint, px
  min_cluster_quads: 3       # clusters with fewer quads are ground texture (ignored)
  cluster_border_margin: 2.0 # a cluster this close to the edge is at the border ("partial"), px
  fallback_min_fraction: 0.5 # an incomplete inner cluster is retried with at least this fraction of the black squares
  fallback_roi_pad: 0.6      # retry region: the cluster's box padded by this fraction of its longer side
  # ordering, refinement, colours (full resolution)
  order_match_tolerance: 0.3 # an ordering must land each corner within this fraction of half the median corner spacing
  colour_box: 0.15           # half-side of the box averaging a square's grey, fraction of the square side
  subpix_max_iter: 50        # cornerSubPix iterations at most ...
  subpix_epsilon: 1.0e-3     # ... or until a corner moves less than this, px
  max_subpix_shift: 0.5      # cornerSubPix may move a corner at most this fraction of the square side
  # ID circles
  id_centre_box: 0.35        # half-side of the box at circle centres and paper, fraction of the inner circle radius
  ring_points: 8             # points sampled around each circle's ring
  ring_box: 0.25             # half-side of the box at each ring point, fraction of the ring width
  min_ring_px: 3.0           # rings are checked only when at least this wide in the image, px
  # black from white
  local_contrast: true       # squares judged pair by pair, each ID circle against its own surroundings
                             # (false: against the board's median black/white, the thesis's rule)
  paper_box: 0.3             # half-side of the box at the paper around each circle, fraction of the paper gap
  interior_radius: 0.6       # points at this fraction of a circle's inner radius must agree with its centre
  ring_dark: 0.1             # an unresolved ring darkens its place by this fraction of the contrast per px of width
pipeline:
  workers: 0                 # detection processes; 0 = one per CPU core
  chunksize: 2               # frames handed to a worker at a time
