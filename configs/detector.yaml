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
pipeline:
  workers: 0                 # detection processes; 0 = one per CPU core
  chunksize: 2               # frames handed to a worker at a time
