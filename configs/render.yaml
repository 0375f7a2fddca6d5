# Image renderer (fgloc.vision.render.RenderConfig); every value here equals the dataclass
# default.  Used by `fgloc simulate OUT/ --images`.
render:
  resolution_scale: 1.0      # scales the camera (image size and K) before rendering
  supersample: 3             # s x s samples per pixel inside sheets (anti-aliasing)
  texture_dpi: 254.0         # sheet raster the sheets are sampled from (10 px/mm)
  paper_level: 225.0         # gray of the paper, before the frame's gain
  ink_level: 25.0            # gray of the printed black
  ground_mean: 110.0         # gray mean of the textured ground
  ground_contrast: 30.0      # its standard deviation
  ground_texel: 0.004        # ground texture cell, metres
  ground_tile: 1024          # periodic texture size in cells (4.1 m at 4 mm)
  ground_beta: 1.6           # 1/f^beta spectrum (natural-looking ground)
  ground_seed: 7             # same ground in every frame of a flight
  sky_level: 200.0           # rays that miss the ground (never at sane attitudes)
  gain_range: [0.8, 1.1]     # per-frame brightness gain, uniform
  offset_range: [-10.0, 10.0]  # per-frame brightness offset, gray levels, uniform
  vignetting: 0.15           # brightness lost at the image corners
  blur_sigma: 0.7            # Gaussian optical blur, pixels
  noise_sigma: 2.0           # Gaussian sensor noise, gray levels
  color: false               # BGR frames instead of grayscale
  image_ext: png             # png or jpg
  jpeg_quality: 95
  rs_block_rows: 8           # rolling shutter (camera.yaml readout_time): rows rendered from one pose
  blur_step_px: 0.5          # motion blur (camera.yaml exposure_time): image motion between sub-exposure renders
  max_blur_samples: 16       # at most this many sub-exposure renders per row block
  # a field's bad day, drawn per frame (none by default): any of motion_blur, shadow, glare,
  # vignetting, gamma, jpeg; each drawn uniformly from its range
  conditions: []
  motion_blur_px: [2.0, 4.0]     # linear motion blur length, px (direction uniform)
  shadow_darkening: [0.3, 0.5]   # light lost on the shadow's side of a straight soft edge
  shadow_penumbra_px: [2.0, 6.0] # width of the soft edge, px
  glare_peak: [300.0, 600.0]     # glare radiance added at its centre, grey levels (> 255 saturates)
  glare_sigma: [0.3, 0.6]        # glare Gaussian radius, fraction of the aimed sheet's square side
  glare_rim: 80.0                # aimed glare: its radiance at the nearest ID circle's rim, grey levels
  field_vignetting: [0.3, 0.5]   # brightness lost at the image corners (replaces vignetting)
  gamma_range: [0.6, 1.6]        # tone curve I' = 255 (I / 255)^gamma
  field_jpeg_quality: 75         # JPEG re-encoding quality
  aim_conditions: true           # shadow edges cross a sheet in view, glare sits beside its ID row
