"""Camera frames rendered from the printed artwork and the motion of the camera.

For every output pixel the renderer asks where its ray meets the world, the way a camera
does, rather than warping a picture and hoping the geometry agrees:

1. **Distortion**: for every *distorted* pixel ``(u, v)`` of the image, the undistorted
   normalised ray ``(x, y, 1)`` with ``distort(x, y) = K^-1 (u, v)`` (OpenCV's 5-coefficient
   model).  It is solved once per camera with ``cv2.undistortPoints`` (iterated to
   convergence), polished by Newton steps on the forward model in numpy and checked
   (residual < 1e-4 px, typically 1e-12), then cached.
2. **Ground**: each ray is intersected with the plane Z_L = 0 and a periodic, seeded
   1/f-noise texture (same ground on every frame of a flight) is looked up there.
3. **Sheets**: each landmark's sheet is a plane homography from the normalised image plane
   to the sheet raster of :func:`fgloc.vision.artwork.ink_coverage`
   (``own = G^-1 (x, y, 1)``, ``G = [r1 r2 t]`` with ``r1, r2, t`` the sheet's own x, y axes
   and origin in the camera frame C).  Inside the sheet's bounding box every pixel is
   supersampled ``s x s`` times at offsets symmetric about the pixel centre and the samples
   are averaged; each sample reads (bilinearly) a raster whose texel matches the sample
   spacing (half-octave mip levels, each rasterised with exact area coverage), so the pixel
   value is its area average of the artwork and no edge is shifted: the truth corners below
   are the right sub-pixel places (measured: OpenCV's finder lands 0.03 px RMS from them).
4. **Sensor**: per-frame brightness (gain and offset drawn from the config), vignetting,
   Gaussian optical blur, Gaussian sensor noise, rounding to 8 bits.
4b. **A field's bad day** (``conditions``, all off by default; :class:`FieldDay`): a soft
   shadow edge, a saturated glare spot, 2-4 px linear motion blur, strong vignetting, a gamma
   change and JPEG re-encoding, each drawn per frame from the frame's generator (shadow edges
   and glare aimed at a sheet in view, glare beside its ID row) or given explicitly.
5. **Motion** (:func:`render_frame_moving`): a rolling shutter (camera.yaml ``readout_time``)
   renders each block of rows from the pose at its rows' time, and an exposure
   (``exposure_time``) averages renders at sub-exposure times centred on it (motion blur);
   the truth corners are then each at its own row's time.

Conventions: OpenCV's pixel-centre convention everywhere (pixel (0, 0) has its centre at
(0.0, 0.0)); camera model and mounting as in the flight-format spec section 1
(``v_B = R_body_camera v_C + t_body_camera``).  Truth corners are
``cv2.projectPoints`` of the true inner corners (spec section 3 order) with the camera's
K and distortion: exactly the function whose inverse renders the pixels.

cv2 is used here (a vision module); numpy for the geometry.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from fgloc import camera as camera_model
from fgloc.config import config_path, load_section
from fgloc.errors import ConfigError, VisionError
from fgloc.flightdata import Camera, LandmarkMap
from fgloc.frames import rot_z
from fgloc.vision import artwork

N_CORNERS = 12
#: A field's ordinary bad day, by name (``RenderConfig.conditions``).
FIELD_CONDITIONS = ("motion_blur", "shadow", "glare", "vignetting", "gamma", "jpeg")


# --------------------------------------------------------------------------- config
@dataclass(frozen=True)
class RenderConfig:
    """Renderer settings (``configs/render.yaml``, section ``render``); defaults equal it.

    resolution_scale : scales the camera (image size, K) before rendering; 1 = as given.
    supersample : samples per pixel along each axis inside sheets (s x s per pixel).
    texture_dpi : resolution of the sheet raster the sheets are sampled from.
    paper_level, ink_level : gray value (0..255, before gain) of the paper and of the ink.
    ground_mean, ground_contrast : gray mean and standard deviation of the ground texture.
    ground_texel : ground texture cell, metres; ground_tile : texture size in cells
        (periodic); ground_beta : spectral slope of the 1/f^beta noise; ground_seed : its seed
        (the ground is the same in every frame of a flight).
    sky_level : gray value of rays that miss the ground (never at sane attitudes).
    gain_range, offset_range : per-frame brightness ``I' = gain I + offset`` drawn uniformly.
    vignetting : relative brightness lost at the image corners (cos^4-like falloff).
    blur_sigma : Gaussian optical blur, pixels (1 sigma); 0 disables.
    noise_sigma : additive Gaussian sensor noise, gray levels (1 sigma); 0 disables.
    color : write BGR images (ground tinted, sheet neutral) instead of grayscale.
    image_ext : ``png`` or ``jpg``; jpeg_quality : quality of jpg frames.
    rs_block_rows : rows rendered from one pose under a rolling shutter (camera.yaml
        ``readout_time``), see :func:`render_frame_moving`.
    blur_step_px, max_blur_samples : motion blur over camera.yaml ``exposure_time``: renders
        at sub-exposure times at most ``blur_step_px`` of image motion apart, at most
        ``max_blur_samples`` of them.
    conditions : the field's bad day drawn for every frame, names of :data:`FIELD_CONDITIONS`
        (empty: none); the ranges below are drawn uniformly:
    motion_blur_px : length of the linear motion blur, pixels (direction uniform).
    shadow_darkening : fraction of the light the shadowed side loses.
    shadow_penumbra_px : width of the shadow's soft edge (0 to 100 % of the darkening), pixels.
    glare_peak : the glare's added radiance at its centre, grey levels (above 255: saturated).
    glare_sigma : the glare's Gaussian radius (1 sigma), fraction of the aimed sheet's square side.
    glare_rim : the glare's radiance at the nearest ID circle's rim (aimed glare), grey levels.
    field_vignetting : relative brightness lost at the image corners (replaces ``vignetting``).
    gamma_range : the tone curve's exponent, ``I' = 255 (I / 255)^gamma``.
    field_jpeg_quality : JPEG quality the frame is re-encoded with.
    aim_conditions : shadow edges cross, and glare spots sit beside the ID row of, a sheet
        wholly in view (anywhere in the image when none is, or when false).
    """

    resolution_scale: float = 1.0
    supersample: int = 3
    texture_dpi: float = 254.0
    paper_level: float = 225.0
    ink_level: float = 25.0
    ground_mean: float = 110.0
    ground_contrast: float = 30.0
    ground_texel: float = 0.004
    ground_tile: int = 1024
    ground_beta: float = 1.6
    ground_seed: int = 7
    sky_level: float = 200.0
    gain_range: tuple[float, float] = (0.8, 1.1)
    offset_range: tuple[float, float] = (-10.0, 10.0)
    vignetting: float = 0.15
    blur_sigma: float = 0.7
    noise_sigma: float = 2.0
    color: bool = False
    image_ext: str = "png"
    jpeg_quality: int = 95
    rs_block_rows: int = 8
    blur_step_px: float = 0.5
    max_blur_samples: int = 16
    conditions: tuple[str, ...] = ()
    motion_blur_px: tuple[float, float] = (2.0, 4.0)
    shadow_darkening: tuple[float, float] = (0.3, 0.5)
    shadow_penumbra_px: tuple[float, float] = (2.0, 6.0)
    glare_peak: tuple[float, float] = (300.0, 600.0)
    glare_sigma: tuple[float, float] = (0.3, 0.6)
    glare_rim: float = 80.0
    field_vignetting: tuple[float, float] = (0.3, 0.5)
    gamma_range: tuple[float, float] = (0.6, 1.6)
    field_jpeg_quality: int = 75
    aim_conditions: bool = True

    def __post_init__(self):
        if self.resolution_scale <= 0:
            raise ConfigError(f"render.resolution_scale: expected > 0, got {self.resolution_scale}")
        if self.supersample < 1:
            raise ConfigError(f"render.supersample: expected >= 1, got {self.supersample}")
        if self.texture_dpi <= 0:
            raise ConfigError(f"render.texture_dpi: expected > 0, got {self.texture_dpi}")
        if self.image_ext not in ("png", "jpg"):
            raise ConfigError(f"render.image_ext: expected png or jpg, got {self.image_ext!r}")
        for name in ("gain_range", "offset_range"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ConfigError(f"render.{name}: expected [low, high] with low <= high, got {[lo, hi]}")
        if self.rs_block_rows < 1:
            raise ConfigError(f"render.rs_block_rows: expected >= 1, got {self.rs_block_rows}")
        if not self.blur_step_px > 0:
            raise ConfigError(f"render.blur_step_px: expected > 0, got {self.blur_step_px}")
        if self.max_blur_samples < 1:
            raise ConfigError(f"render.max_blur_samples: expected >= 1, got {self.max_blur_samples}")
        if self.ground_tile < 8:
            raise ConfigError(f"render.ground_tile: expected >= 8, got {self.ground_tile}")
        unknown = [c for c in self.conditions if c not in FIELD_CONDITIONS]
        if unknown:
            raise ConfigError(f"render.conditions: unknown condition {unknown[0]!r}; expected any of "
                              f"{', '.join(FIELD_CONDITIONS)}")
        bounds = {"motion_blur_px": (0.0, 100.0), "shadow_darkening": (0.0, 1.0), "shadow_penumbra_px": (0.0, 1e4),
                  "glare_peak": (0.0, 1e5), "glare_sigma": (1e-3, 100.0), "field_vignetting": (0.0, 1.0),
                  "gamma_range": (0.05, 20.0)}
        for name, (lo_ok, hi_ok) in bounds.items():
            lo, hi = getattr(self, name)
            if not lo_ok <= lo <= hi <= hi_ok:
                raise ConfigError(f"render.{name}: expected [low, high] with {lo_ok:g} <= low <= high <= {hi_ok:g}, "
                                  f"got {[lo, hi]}")
        if not self.glare_rim > 0:
            raise ConfigError(f"render.glare_rim: expected > 0, got {self.glare_rim}")
        if not 1 <= self.field_jpeg_quality <= 100:
            raise ConfigError(f"render.field_jpeg_quality: expected 1..100, got {self.field_jpeg_quality}")


def load_render_config(path=None) -> RenderConfig:
    """The ``render:`` section of ``path`` (default: the bundled ``configs/render.yaml``)."""
    return load_section(RenderConfig, config_path(path or "render"), "render")


def scale_camera(camera: Camera, scale: float) -> Camera:
    """The same camera at ``scale`` times the resolution (same field of view).

    Pixel-centre convention: a point at ``u`` maps to ``(u + 0.5) scale - 0.5``, so
    ``f' = scale f`` and ``c' = scale (c + 0.5) - 0.5``; the distortion (a function of the
    normalised coordinates) is unchanged.
    """
    if scale == 1.0:
        return camera
    w, h = camera.image_size
    K = np.array(camera.K, float).copy()
    K[0, 0] *= scale
    K[1, 1] *= scale
    K[0, 1] *= scale
    K[0, 2] = scale * (K[0, 2] + 0.5) - 0.5
    K[1, 2] = scale * (K[1, 2] + 0.5) - 0.5
    size = (int(round(w * scale)), int(round(h * scale)))
    return replace(camera, image_size=size, K=K)


# --------------------------------------------------------------------------- distortion
def distort_normalised(xy: np.ndarray, dist, model: str = "plumb_bob") -> np.ndarray:
    """The lens's distortion of normalised coordinates (..., 2) -> (..., 2)
    (:func:`fgloc.camera.distort_normalised`)."""
    return camera_model.distort_normalised(xy, dist, model)


def undistort_normalised(xy_d: np.ndarray, dist, initial: np.ndarray | None = None, iterations: int = 4,
                         model: str = "plumb_bob") -> np.ndarray:
    """Invert :func:`distort_normalised` (:func:`fgloc.camera.undistort_normalised`; Newton
    steps to convergence, ``iterations`` is kept for callers and not needed)."""
    return camera_model.undistort_normalised(xy_d, dist, model, initial)


@functools.lru_cache(maxsize=2)
def _ray_map_cached(size: tuple[int, int], K_key: bytes, dist_key: bytes, model: str = "plumb_bob") -> np.ndarray:
    w, h = size
    K = np.frombuffer(K_key).reshape(3, 3)
    dist = np.frombuffer(dist_key)
    out = np.empty((h, w, 2), np.float64)
    uu = np.arange(w, dtype=np.float64)
    Kinv = np.linalg.inv(K)
    zero = not np.any(dist)
    rows = max(1, 2_000_000 // max(w, 1))
    for v0 in range(0, h, rows):
        v = np.arange(v0, min(h, v0 + rows), dtype=np.float64)
        U, V = np.meshgrid(uu, v)
        pts = np.stack([U, V, np.ones_like(U)], -1) @ Kinv.T
        xy_d = pts[..., :2] / pts[..., 2:3]
        if zero:
            out[v0:v0 + len(v)] = xy_d
            continue
        guess = None
        if model == "plumb_bob":
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)
            guess = cv2.undistortPoints(np.stack([U, V], -1).reshape(-1, 1, 2), K, dist, criteria=crit)
            guess = guess.reshape(xy_d.shape)
        xy = camera_model.undistort_normalised(xy_d, dist, model, guess)
        with np.errstate(invalid="ignore"):
            resid_px = np.abs(camera_model.distort_normalised(xy, dist, model) - xy_d).max() * max(K[0, 0], K[1, 1])
        if not resid_px < 1e-4:
            raise VisionError(f"camera.yaml: dist {dist.tolist()} cannot be inverted over the image "
                              f"(residual {resid_px:.3g} px); the renderer needs a monotonic distortion")
        out[v0:v0 + len(v)] = xy
    out.setflags(write=False)
    return out


def _dist5(camera: Camera) -> np.ndarray:
    """The camera's k1, k2, p1, p2, k3 (zero-padded); higher OpenCV models are refused.
    The equidistant lens's k1..k4 as they are."""
    d = np.array(camera.dist, np.float64).ravel()
    if camera.distortion_model != "plumb_bob":
        return np.ascontiguousarray(camera_model.lens(camera)[0])
    if len(d) > 5 and np.any(d[5:] != 0):
        raise VisionError(f"camera.yaml: dist has {len(d)} coefficients; the renderer models "
                          f"OpenCV's 5-coefficient distortion (k1, k2, p1, p2, k3)")
    return np.ascontiguousarray(np.r_[d, np.zeros(5)][:5])


def ray_map(camera: Camera) -> np.ndarray:
    """(H, W, 2) float64 undistorted normalised ray ``(x, y)`` (with z = 1, camera frame C)
    of every distorted pixel; cached per camera."""
    K = np.ascontiguousarray(np.array(camera.K, np.float64))
    dist = _dist5(camera)
    return _ray_map_cached(tuple(int(v) for v in camera.image_size), K.tobytes(), dist.tobytes(),
                           camera.distortion_model)


def ray_bounds(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (2,) the range of normalised ray coordinates covered by the image."""
    K = np.ascontiguousarray(np.array(camera.K, np.float64))
    dist = _dist5(camera)
    return _ray_bounds_cached(tuple(int(v) for v in camera.image_size), K.tobytes(), dist.tobytes(),
                              camera.distortion_model)


@functools.lru_cache(maxsize=2)
def _ray_bounds_cached(size, K_key, dist_key, model="plumb_bob"):
    flat = _ray_map_cached(size, K_key, dist_key, model).reshape(-1, 2)
    return flat.min(0), flat.max(0)


def project_points(camera: Camera, X_C: np.ndarray) -> np.ndarray:
    """(n, 3) points in the camera frame C -> (n, 2) distorted pixels
    (:func:`fgloc.camera.project`)."""
    return camera_model.project(np.asarray(X_C, float).reshape(-1, 3), camera)


# --------------------------------------------------------------------------- textures
@functools.lru_cache(maxsize=32)
def _sheet_texture(landmark_id: int, dpi: float) -> np.ndarray:
    """(H, W) float32 ink coverage of one sheet at ``dpi`` (exact pixel-area coverage;
    read-only, cached)."""
    tex = artwork.ink_coverage(landmark_id, dpi)
    tex.setflags(write=False)
    return tex


def texture_level(footprint: float, max_dpi: float) -> float:
    """The dpi of the sheet raster to sample when one sample covers ``footprint`` texels
    of the ``max_dpi`` raster: half-octave levels ``max_dpi / 2**(L/2)`` with the texel
    closest to the sample spacing (a box-filtered mip level), never finer than ``max_dpi``."""
    level = max(0, int(round(2.0 * np.log2(max(footprint, 1e-9)))))
    return float(max_dpi / 2.0 ** (level / 2.0))


@functools.lru_cache(maxsize=2)
def ground_texture(seed: int, tile: int, beta: float) -> np.ndarray:
    """(tile, tile) float32 periodic 1/f^beta noise with zero mean and unit deviation."""
    rng = np.random.default_rng(seed)
    f = np.fft.fftfreq(tile)
    fr = np.hypot(f[:, None], f[None, :])
    fr[0, 0] = 1.0
    spectrum = (rng.standard_normal((tile, tile)) + 1j * rng.standard_normal((tile, tile))) / fr ** (beta / 2.0)
    spectrum[0, 0] = 0.0
    g = np.fft.ifft2(spectrum).real
    g = (g - g.mean()) / g.std()
    g = g.astype(np.float32)
    g.setflags(write=False)
    return g


# --------------------------------------------------------------------------- geometry
def camera_pose(camera: Camera, R_L_B: np.ndarray, p_L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_C_L, p_cam_L): rotation L -> C and the camera centre in L (spec section 1 mounting)."""
    R_L_B = np.asarray(R_L_B, float)
    R_L_C = R_L_B @ np.asarray(camera.R_body_camera, float)
    p_cam_L = np.asarray(p_L, float) + R_L_B @ np.asarray(camera.t_body_camera, float)
    return R_L_C.T, p_cam_L


def _check_landmarks(landmarks: LandmarkMap) -> None:
    if tuple(landmarks.squares) != artwork.BOARD_SQUARES or landmarks.id_bits != artwork.ID_BITS:
        raise VisionError(
            f"landmarks.yaml: the renderer draws the spec's design (squares {list(artwork.BOARD_SQUARES)}, "
            f"id_bits {artwork.ID_BITS}), got squares {list(landmarks.squares)}, id_bits {landmarks.id_bits}")
    if not landmarks.square_size > 0:
        raise VisionError(f"landmarks.yaml: square_size: expected > 0, got {landmarks.square_size}")


def true_corners_px(camera: Camera, landmarks: LandmarkMap, R_L_B, p_L) -> dict[int, np.ndarray]:
    """{id: (12, 2)} distorted pixel positions of the inner corners of every landmark whose 12
    corners are all in front of the camera and inside the image ``[0, W-1] x [0, H-1]``."""
    R_C_L, p_cam = camera_pose(camera, R_L_B, p_L)
    w, h = camera.image_size
    out = {}
    lo, hi = ray_bounds(camera)
    for lm in landmarks.landmarks:
        X_C = (landmarks.corners_L(lm.id) - p_cam) @ R_C_L.T
        if np.any(X_C[:, 2] <= 1e-6):
            continue
        xy = X_C[:, :2] / X_C[:, 2:3]
        if np.any(xy < lo) or np.any(xy > hi):      # outside the image (and where distortion may fold)
            continue
        uv = project_points(camera, X_C)
        if np.all((uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)):
            out[lm.id] = uv
    return out


def sheet_in_view(camera: Camera, landmarks: LandmarkMap, landmark_id: int, R_L_B, p_L) -> bool:
    """Whether the whole sheet (all of its outline) is inside the image."""
    R_C_L, p_cam = camera_pose(camera, R_L_B, p_L)
    lm = landmarks.by_id()[landmark_id]
    outline = artwork.sheet_outline_own(landmarks.square_size)
    s = np.linspace(0.0, 1.0, 9)[:-1, None]
    dense = np.concatenate([outline[i] + s * (outline[(i + 1) % 4] - outline[i]) for i in range(4)])
    X_L = np.c_[dense, np.zeros(len(dense))] @ rot_z(lm.yaw).T + lm.position
    X_C = (X_L - p_cam) @ R_C_L.T
    if np.any(X_C[:, 2] <= 1e-6):
        return False
    lo, hi = ray_bounds(camera)
    xy = X_C[:, :2] / X_C[:, 2:3]
    if np.any(xy < lo) or np.any(xy > hi):
        return False
    uv = project_points(camera, X_C)
    w, h = camera.image_size
    return bool(np.all((uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)))


def _sheet_bbox(camera, landmarks, lm_yaw, lm_pos, R_C_L, p_cam):
    """Pixel bounding box (u0, u1, v0, v1), inclusive, of the visible part of a sheet, or
    None when it cannot be seen.

    The sheet's outline in normalised coordinates is intersected (as a bounding rectangle)
    with the rectangle the image covers (plus a small margin, so that the distortion
    polynomial is only evaluated where it is monotonic), and that rectangle's boundary is
    projected through the distortion.
    """
    w, h = camera.image_size
    outline = artwork.sheet_outline_own(landmarks.square_size)
    X_C = (np.c_[outline, np.zeros(4)] @ rot_z(lm_yaw).T + lm_pos - p_cam) @ R_C_L.T
    if np.all(X_C[:, 2] <= 1e-6):
        return None
    if np.any(X_C[:, 2] <= 1e-6):
        return 0, w - 1, 0, h - 1          # partly behind the camera: be safe
    lo, hi = ray_bounds(camera)
    margin = 0.02 * (hi - lo)
    xy = X_C[:, :2] / X_C[:, 2:3]
    nlo = np.maximum(xy.min(0), lo - margin)
    nhi = np.minimum(xy.max(0), hi + margin)
    if np.any(nlo > nhi):
        return None
    t = np.linspace(0.0, 1.0, 33)
    edge = np.concatenate([
        np.c_[nlo[0] + t * (nhi[0] - nlo[0]), np.full_like(t, nlo[1])],
        np.c_[nlo[0] + t * (nhi[0] - nlo[0]), np.full_like(t, nhi[1])],
        np.c_[np.full_like(t, nlo[0]), nlo[1] + t * (nhi[1] - nlo[1])],
        np.c_[np.full_like(t, nhi[0]), nlo[1] + t * (nhi[1] - nlo[1])]])
    uv = camera_model.normalised_to_pixels(distort_normalised(edge, _dist5(camera), camera.distortion_model), camera.K)
    u0, v0 = np.floor(uv.min(0)).astype(int) - 2
    u1, v1 = np.ceil(uv.max(0)).astype(int) + 2
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w - 1), min(v1, h - 1)
    if u0 > u1 or v0 > v1:
        return None
    return int(u0), int(u1), int(v0), int(v1)


def render_frame(camera: Camera, landmarks_true: LandmarkMap, R_L_B, p_L, config: RenderConfig | None = None,
                 rng=None, field: FieldDay | None = None) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """Render one camera frame from one pose (a global shutter, no motion during the exposure).

    Parameters
    ----------
    camera : Camera
        Intrinsics, distortion, image size and mounting (rendered at ``camera.image_size``;
        ``config.resolution_scale`` is applied by :func:`render_flight`, not here).
    landmarks_true : LandmarkMap
        Where the sheets really lie (L frame, metres).
    R_L_B : ndarray (3, 3)
        Body attitude in L (FLU body).
    p_L : ndarray (3,)
        Body origin in L, metres.
    config : RenderConfig, optional
    rng : seed or Generator, optional
        Draws the frame's brightness and sensor noise (and, from a child generator, the
        conditions of ``config.conditions``).
    field : FieldDay, optional
        The frame's bad-day conditions as given (then ``config.conditions`` is not drawn).

    Returns
    -------
    image : ndarray (H, W) uint8, or (H, W, 3) uint8 BGR when ``config.color``
    corners_truth : dict {id: ndarray (12, 2)}
        Distorted pixel positions (OpenCV pixel-centre convention) of the 12 inner corners,
        spec section 3 order, of every landmark whose corners are all inside the image.
    """
    config = config or RenderConfig()
    rng = np.random.default_rng(rng)
    _check_landmarks(landmarks_true)
    R_L_B, p_L = _check_pose(R_L_B, p_L)
    field = _field_day_for(config, camera, landmarks_true, R_L_B, p_L, rng, field)
    img, sheet_alpha = _render_scene(camera, landmarks_true, R_L_B, p_L, config)
    return (_sensor(img, sheet_alpha, camera, config, rng, field),
            true_corners_px(camera, landmarks_true, R_L_B, p_L))


def _check_pose(R_L_B, p_L):
    R_L_B = np.asarray(R_L_B, float)
    p_L = np.asarray(p_L, float)
    if R_L_B.shape != (3, 3) or p_L.shape != (3,) or not (np.all(np.isfinite(R_L_B)) and np.all(np.isfinite(p_L))):
        raise VisionError(f"render_frame: expected a finite (3, 3) R_L_B and (3,) p_L, got {R_L_B.shape}, {p_L.shape}")
    return R_L_B, p_L


def _render_scene(camera: Camera, landmarks_true: LandmarkMap, R_L_B, p_L, config: RenderConfig,
                  rows: tuple[int, int] | None = None, dpis: dict | None = None, levels_only: bool = False,
                  ids=None):
    """The scene's radiance (float32 gray, before the sensor) for image rows ``rows`` =
    (first, stop) (default: all), seen from one body pose; and the sheets' coverage alpha
    of those rows (when ``config.color``, else None).  ``dpis`` ({id: dpi}) fixes each sheet's
    raster level (so row blocks of one frame sample the same level); otherwise it is chosen
    from the sheet's footprint and, when ``dpis`` is a dict, recorded in it (``levels_only``:
    only that, no pixels; returns (None, None)).  ``ids``: draw only these sheets (the others
    are known not to reach these rows)."""
    w, h = camera.image_size
    r0, r1 = (0, h) if rows is None else (max(0, int(rows[0])), min(h, int(rows[1])))
    rays = ray_map(camera)
    R_C_L, p_cam = camera_pose(camera, R_L_B, p_L)
    R_L_C = R_C_L.T

    # ---- ground: intersect every pixel ray with Z_L = 0 (one sample per pixel)
    img = np.empty((r1 - r0, w), np.float32)
    step = max(1, 1_000_000 // w)
    gtex = ground_texture(config.ground_seed, config.ground_tile, config.ground_beta)
    for v0 in range(r0, r1 if not levels_only else r0, step):
        r = rays[v0:min(v0 + step, r1)]
        d_L = r[..., 0:1] * R_L_C[:, 0] + r[..., 1:2] * R_L_C[:, 1] + R_L_C[:, 2]
        t = -p_cam[2] / d_L[..., 2]
        hit = t > 0
        gx = ((p_cam[0] + t * d_L[..., 0]) / config.ground_texel).astype(np.float32)
        gy = ((p_cam[1] + t * d_L[..., 1]) / config.ground_texel).astype(np.float32)
        gx = np.where(hit, np.mod(gx, config.ground_tile), 0).astype(np.float32)
        gy = np.where(hit, np.mod(gy, config.ground_tile), 0).astype(np.float32)
        g = cv2.remap(gtex, gx, gy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        img[v0 - r0:v0 - r0 + len(r)] = np.where(hit, config.ground_mean + config.ground_contrast * g, config.sky_level)
    sheet_alpha = np.zeros((r1 - r0, w), np.float32) if config.color else None

    # ---- sheets: supersampled homography lookups into the sheet raster
    s = config.supersample
    offsets = (np.arange(s) + 0.5) / s - 0.5                     # symmetric about the centre
    for lm in landmarks_true.landmarks:
        if ids is not None and int(lm.id) not in ids:
            continue
        R_C_own = R_C_L @ rot_z(lm.yaw)
        G = np.column_stack([R_C_own[:, 0], R_C_own[:, 1], R_C_L @ (np.asarray(lm.position, float) - p_cam)])
        if abs(np.linalg.det(G)) < 1e-12:
            continue                                             # camera in the sheet's plane
        G_inv = np.linalg.inv(G)
        box = _sheet_bbox(camera, landmarks_true, lm.yaw, np.asarray(lm.position, float), R_C_L, p_cam)
        if box is None:
            continue
        u0, u1, v0, v1 = box
        v0, v1 = max(v0, r0), min(v1, r1 - 1)
        if v0 > v1:
            continue                                             # not in these rows
        # local Jacobian of the ray map (central differences; the map is smooth, so the
        # first-order expansion is exact to ~1e-6 px over a pixel)
        pu0, pv0 = (1 if u0 > 0 else 0), (1 if v0 > 0 else 0)
        pu1, pv1 = (1 if u1 < w - 1 else 0), (1 if v1 < h - 1 else 0)
        R = rays[v0 - pv0:v1 + 1 + pv1, u0 - pu0:u1 + 1 + pu1]
        core = (slice(pv0, R.shape[0] - pv1), slice(pu0, R.shape[1] - pu1))
        dRu = np.gradient(R, axis=1)[core]
        dRv = np.gradient(R, axis=0)[core] if R.shape[0] > 1 else np.zeros_like(R[core])
        R0 = R[core]
        # texture level: sample a raster whose texel matches the sample spacing, so that
        # s x s point samples of the box-filtered raster are the pixel's area average
        if dpis and int(lm.id) in dpis:
            dpi = dpis[int(lm.id)]
        else:
            A0 = artwork.own_to_pixel_matrix(config.texture_dpi, landmarks_true.square_size)
            M0 = np.vstack([(A0 @ G_inv)[:2], G_inv[2]])
            dpi = texture_level(_footprint(M0, R0, dRu, dRv) / s, config.texture_dpi)
            if dpis is not None:
                dpis[int(lm.id)] = dpi
        if levels_only:
            continue
        tex = _sheet_texture(int(lm.id), dpi)
        M = np.vstack([(artwork.own_to_pixel_matrix(dpi, landmarks_true.square_size) @ G_inv)[:2], G_inv[2]])
        ppm = dpi / artwork.MM_PER_INCH
        u_max = artwork.SHEET_MM[0] * ppm - 0.5                  # the sheet's edges in texels
        v_max = artwork.SHEET_MM[1] * ppm - 0.5
        # the homography numerators are linear in the ray: expand them once per pixel
        base = [(M[j, 0] * R0[..., 0] + M[j, 1] * R0[..., 1] + M[j, 2]).astype(np.float32) for j in range(3)]
        du = [(M[j, 0] * dRu[..., 0] + M[j, 1] * dRu[..., 1]).astype(np.float32) for j in range(3)]
        dv = [(M[j, 0] * dRv[..., 0] + M[j, 1] * dRv[..., 1]).astype(np.float32) for j in range(3)]
        cov_sum = np.zeros(R0.shape[:2], np.float32)
        alpha_sum = np.zeros(R0.shape[:2], np.float32)
        for oy in offsets.astype(np.float32):
            for ox in offsets.astype(np.float32):
                hx, hy, hw = (base[j] + ox * du[j] + oy * dv[j] for j in range(3))
                front = hw > 1e-9                                # in front of the camera
                inv = np.where(front, 1.0 / np.where(front, hw, 1.0), 0.0).astype(np.float32)
                mx = np.where(front, hx * inv, -10.0).astype(np.float32)
                my = np.where(front, hy * inv, -10.0).astype(np.float32)
                inside = front & (mx >= -0.5) & (mx <= u_max) & (my >= -0.5) & (my <= v_max)
                cov = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
                cov_sum += np.where(inside, cov, 0.0).astype(np.float32)
                alpha_sum += inside
        n_samples = np.float32(s * s)
        alpha = alpha_sum / n_samples
        sheet = (config.paper_level * alpha_sum - (config.paper_level - config.ink_level) * cov_sum) / n_samples
        region = img[v0 - r0:v1 + 1 - r0, u0:u1 + 1]
        region[...] = sheet + (1.0 - alpha) * region
        if sheet_alpha is not None:
            a_reg = sheet_alpha[v0 - r0:v1 + 1 - r0, u0:u1 + 1]
            a_reg[...] = np.maximum(a_reg, alpha)
    return (None, None) if levels_only else (img, sheet_alpha)


def _sensor(img, sheet_alpha, camera: Camera, config: RenderConfig, rng, field: FieldDay | None = None) -> np.ndarray:
    """The sensor: vignetting, per-frame brightness, optical blur, noise, 8 bits; with
    ``field``, the shadow (on the scene's light), glare (added radiance) and motion blur
    before it, the gamma curve before the rounding and the JPEG re-encoding after it."""
    gain = rng.uniform(*config.gain_range)
    offset = rng.uniform(*config.offset_range)
    field = field or FieldDay()
    if field.shadow is not None:
        img = img * shadow_factor(img.shape, field.shadow)
    if field.glare is not None:
        img = img + glare_radiance(img.shape, field.glare)
    if field.motion_blur is not None:
        img = cv2.filter2D(img, -1, motion_blur_kernel(*field.motion_blur), borderType=cv2.BORDER_REFLECT)
    vig = _vignetting(camera, config.vignetting if field.vignetting is None else field.vignetting)
    if config.color:
        tint = np.array([0.80, 1.00, 0.92], np.float32)           # B, G, R of the ground
        ground_mix = (1.0 - sheet_alpha)[..., None]
        img3 = img[..., None] * (ground_mix * tint + (1.0 - ground_mix))
        out = img3 * (vig * gain)[..., None] + offset
    else:
        out = img * (vig * gain) + offset
    if config.blur_sigma > 0:
        out = cv2.GaussianBlur(out, (0, 0), config.blur_sigma, borderType=cv2.BORDER_REFLECT)
    if config.noise_sigma > 0:
        out = out + rng.standard_normal(out.shape).astype(np.float32) * np.float32(config.noise_sigma)
    if field.gamma is not None:
        out = np.float32(255.0) * (np.clip(out, 0.0, 255.0) / np.float32(255.0)) ** np.float32(field.gamma)
    out = np.clip(np.rint(out), 0, 255).astype(np.uint8)
    return out if field.jpeg_quality is None else jpeg_roundtrip(out, field.jpeg_quality)


def exposure_offsets(camera: Camera, landmarks_true: LandmarkMap, pose_at, t_frame: float,
                     config: RenderConfig) -> np.ndarray:
    """Sub-exposure sample times (s, relative to a row's time), symmetric about 0 across
    ``camera.exposure_time``: as many as make the image move at most ``config.blur_step_px``
    between samples (at most ``config.max_blur_samples``), judged by the inner corners of
    every sheet in view and the image's principal ray on the ground."""
    e = float(camera.exposure_time or 0.0)
    if e <= 0:
        return np.zeros(1)
    R, p = pose_at(np.array([t_frame - 0.5 * e, t_frame + 0.5 * e]))
    a = true_corners_px(camera, landmarks_true, R[0], p[0])
    b = true_corners_px(camera, landmarks_true, R[1], p[1])
    motion = [float(np.max(np.linalg.norm(a[i] - b[i], axis=1))) for i in set(a) & set(b)]
    R_C_L0, c0 = camera_pose(camera, R[0], p[0])
    R_C_L1, c1 = camera_pose(camera, R[1], p[1])
    ray = R_C_L0.T @ np.array([0.0, 0.0, 1.0])
    if ray[2] < -1e-6:                                       # the principal ray meets the ground
        X = c0 - c0[2] / ray[2] * ray
        uv = project_points(camera, np.stack([R_C_L0 @ (X - c0), R_C_L1 @ (X - c1)]))
        motion.append(float(np.linalg.norm(uv[1] - uv[0])))
    n = int(np.clip(np.ceil(max(motion, default=0.0) / config.blur_step_px), 1, config.max_blur_samples))
    return ((np.arange(n) + 0.5) / n - 0.5) * e


def render_frame_moving(camera: Camera, landmarks_true: LandmarkMap, pose_at, t_frame: float,
                        config: RenderConfig | None = None, rng=None,
                        field: FieldDay | None = None) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """Render one frame of a moving camera: rolling shutter row by row, motion blur over the
    exposure (spec section 1: row ``v`` is exposed at ``t_frame + readout_time v / H``).

    The image is rendered in blocks of ``config.rs_block_rows`` rows, each from the pose at
    its middle row's time (the pose error is at most half a block's readout: with 8 rows of
    a 1944-row, 50 ms readout, 0.1 ms — 0.1 px at 1000 px/s of image motion); each block is
    the average of renders at the sub-exposure times of :func:`exposure_offsets`, centred on
    the block's time.  The sensor (brightness, blur, noise) is applied once to the whole frame.

    Parameters
    ----------
    camera : Camera, with ``readout_time`` (s, 0 = global shutter) and ``exposure_time``
        (s or None = no motion blur).
    pose_at : callable t (n,) -> (R_L_B (n, 3, 3), p_L (n, 3)), the true body pose.
    t_frame : float, the time row 0 is exposed (the frame stamp on the pose's clock).
    field : FieldDay, optional, as :func:`render_frame` (drawn, when ``config.conditions``,
        at the mid-frame pose).

    Returns
    -------
    image : as :func:`render_frame`
    corners_truth : dict {id: (12, 2)}, each corner where the row-time projection puts it
        (:func:`fgloc.sim.rolling_shutter.rolling_shutter_project`), for every landmark
        whose corners all lie in front of the camera and inside the image.
    """
    from fgloc.sim.rolling_shutter import rolling_shutter_project

    config = config or RenderConfig()
    rng = np.random.default_rng(rng)
    _check_landmarks(landmarks_true)
    w, h = camera.image_size
    readout = float(camera.readout_time)
    offsets = exposure_offsets(camera, landmarks_true, pose_at, t_frame + 0.5 * readout, config)
    block = h if readout == 0 else int(config.rs_block_rows)
    dpis: dict = {}
    R_mid, p_mid = pose_at(np.array([t_frame + 0.5 * readout]))
    field = _field_day_for(config, camera, landmarks_true, R_mid[0], p_mid[0], rng, field)
    _render_scene(camera, landmarks_true, R_mid[0], p_mid[0], config, dpis=dpis, levels_only=True)
    # the rows each sheet can reach during this frame: its pixel boxes at the first and last
    # row's extreme sub-exposure times and mid-frame, joined, plus a margin (the motion over
    # one frame's readout is close to linear)
    R_x, p_x = pose_at(np.array([t_frame + offsets[0], t_frame + 0.5 * readout, t_frame + readout + offsets[-1]]))
    reach = {}
    for lm in landmarks_true.landmarks:
        boxes = []
        for R_, p_ in zip(R_x, p_x):
            R_C_L, p_cam = camera_pose(camera, R_, p_)
            box = _sheet_bbox(camera, landmarks_true, lm.yaw, np.asarray(lm.position, float), R_C_L, p_cam)
            if box is not None:
                boxes.append(box)
        if boxes:
            margin = 8 + block
            reach[int(lm.id)] = (min(b[2] for b in boxes) - margin, max(b[3] for b in boxes) + margin)
    img = np.zeros((h, w), np.float32)
    sheet_alpha = np.zeros((h, w), np.float32) if config.color else None
    for v0 in range(0, h, block):
        v1 = min(h, v0 + block)
        ids = {i for i, (a, b) in reach.items() if a <= v1 - 1 and b >= v0}
        t_row = t_frame + readout * (0.5 * (v0 + v1 - 1)) / h
        R, p = pose_at(t_row + offsets)
        for i in range(len(offsets)):
            part, alpha = _render_scene(camera, landmarks_true, *_check_pose(R[i], p[i]), config, rows=(v0, v1),
                                        dpis=dpis, ids=ids)
            img[v0:v1] += part
            if sheet_alpha is not None:
                sheet_alpha[v0:v1] += alpha
    img /= np.float32(len(offsets))
    if sheet_alpha is not None:
        sheet_alpha /= np.float32(len(offsets))
    corners = {}
    for lm in landmarks_true.landmarks:
        uv, _, p_C = rolling_shutter_project(landmarks_true.corners_L(lm.id), pose_at, t_frame, camera, readout)
        if np.all(p_C[:, 2] > 1e-6) and np.all((uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0)
                                                & (uv[:, 1] <= h - 1)):
            corners[int(lm.id)] = uv
    return _sensor(img, sheet_alpha, camera, config, rng, field), corners


def _footprint(M: np.ndarray, R0: np.ndarray, dRu: np.ndarray, dRv: np.ndarray) -> float:
    """Median texels of the raster behind ``M`` (ray -> homogeneous texel) crossed by one
    pixel step, over the sheet's visible pixels (sampled sparsely)."""
    r, ru, rv = R0[::7, ::7], dRu[::7, ::7], dRv[::7, ::7]
    h = [M[j, 0] * r[..., 0] + M[j, 1] * r[..., 1] + M[j, 2] for j in range(3)]
    hu = [M[j, 0] * ru[..., 0] + M[j, 1] * ru[..., 1] for j in range(3)]
    hv = [M[j, 0] * rv[..., 0] + M[j, 1] * rv[..., 1] for j in range(3)]
    ok = h[2] > 1e-9
    if not np.any(ok):
        return 1.0
    w = np.where(ok, h[2], 1.0)
    steps = []
    for d in (hu, hv):
        tu = (d[0] * w - h[0] * d[2]) / w ** 2
        tv = (d[1] * w - h[1] * d[2]) / w ** 2
        steps.append(np.hypot(tu, tv))
    return float(np.median(np.maximum(steps[0], steps[1])[ok]))


def _vignetting(camera: Camera, amount: float) -> np.ndarray:
    """(H, W) float32 relative brightness: 1 at the principal point, ``1 - amount`` at the
    farthest image corner (quadratic in the normalised radius)."""
    w, h = camera.image_size
    K = np.asarray(camera.K, float)
    cx, cy = K[0, 2], K[1, 2]
    if amount == 0:
        return np.ones((h, w), np.float32)
    du = (np.arange(w, dtype=np.float32) - cx) ** 2
    dv = (np.arange(h, dtype=np.float32) - cy) ** 2
    r2 = dv[:, None] + du[None, :]
    return (1.0 - amount * r2 / r2.max()).astype(np.float32)


# --------------------------------------------------------------------------- a field's bad day
@dataclass(frozen=True)
class Shadow:
    """A straight soft shadow edge: pixels with ``(x - point) . normal > 0`` lose
    ``darkening`` of their light, a smoothstep over ``penumbra_px`` centred on the line."""

    point: tuple[float, float]
    normal: tuple[float, float]          # unit vector pointing into the shadow
    darkening: float
    penumbra_px: float


@dataclass(frozen=True)
class Glare:
    """A specular glare spot: ``peak exp(-d^2 / (2 sigma_px^2))`` grey levels of radiance added
    around ``centre`` (saturating the sensor where the total exceeds 255)."""

    centre: tuple[float, float]
    sigma_px: float
    peak: float


@dataclass(frozen=True)
class FieldDay:
    """The concrete conditions of one frame (None: off).

    motion_blur : (length px, direction rad) of a linear blur centred on the exposure's middle
    (the truth corners stay where they are); shadow : :class:`Shadow`; glare : :class:`Glare`;
    vignetting : brightness lost at the image corners (replaces the config's); gamma : the tone
    curve's exponent; jpeg_quality : the frame is JPEG-encoded and decoded at this quality.
    """

    motion_blur: tuple[float, float] | None = None
    shadow: Shadow | None = None
    glare: Glare | None = None
    vignetting: float | None = None
    gamma: float | None = None
    jpeg_quality: int | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """The conditions on, in :data:`FIELD_CONDITIONS` order."""
        return tuple(n for n in FIELD_CONDITIONS if getattr(self, "jpeg_quality" if n == "jpeg" else n) is not None)


@dataclass(frozen=True)
class SheetTarget:
    """Where a sheet wholly in view lies in the image (for aiming shadows and glare):
    ``corners`` (12, 2) inner corners, ``circles`` (bits, 2) ID circle centres, pixels;
    ``square_px`` its mean square side and ``circle_px`` its ID circle radius, pixels."""

    corners: np.ndarray
    circles: np.ndarray
    square_px: float
    circle_px: float


def sheet_targets(camera: Camera, landmarks: LandmarkMap, R_L_B, p_L) -> list[SheetTarget]:
    """:class:`SheetTarget` of every sheet wholly in view from one pose."""
    R_C_L, p_cam = camera_pose(camera, R_L_B, p_L)
    circles_own = artwork.sheet_to_own(artwork.circle_centres_mm(), landmarks.square_size)
    out = []
    for lm in landmarks.landmarks:
        if not sheet_in_view(camera, landmarks, lm.id, R_L_B, p_L):
            continue
        corners = project_points(camera, (landmarks.corners_L(lm.id) - p_cam) @ R_C_L.T)
        X_L = np.c_[circles_own, np.zeros(len(circles_own))] @ rot_z(lm.yaw).T + np.asarray(lm.position, float)
        circles = project_points(camera, (X_L - p_cam) @ R_C_L.T)
        grid = corners.reshape(4, 3, 2)
        square = float(np.mean(np.r_[np.linalg.norm(np.diff(grid, axis=0), axis=2).ravel(),
                                     np.linalg.norm(np.diff(grid, axis=1), axis=2).ravel()]))
        out.append(SheetTarget(corners, circles, square, square * artwork.CIRCLE_DIAMETER_MM / 2.0 / artwork.SQUARE_MM))
    return out


def draw_field_day(config: RenderConfig, camera: Camera, rng, targets=(), names=None) -> FieldDay:
    """Draw the conditions ``names`` (default ``config.conditions``) for one frame from ``rng``.

    With ``config.aim_conditions`` and ``targets`` (:func:`sheet_targets`), a shadow edge
    crosses one sheet's board (through a point inside its inner corners, any direction) and a
    glare spot sits beside its ID row: on the row's far side from the board (within 75 deg),
    where it adds ``glare_rim`` grey levels at one ID circle's rim (sigma ``glare_sigma`` of
    the square side; its saturated core reaches the rim, not the circle).
    """
    rng = np.random.default_rng(rng)
    names = tuple(config.conditions if names is None else names)
    w, h = camera.image_size
    target = targets[int(rng.integers(len(targets)))] if (targets and config.aim_conditions) else None
    kw = {}
    if "motion_blur" in names:
        kw["motion_blur"] = (float(rng.uniform(*config.motion_blur_px)), float(rng.uniform(0.0, np.pi)))
    if "shadow" in names:
        if target is not None:
            a, b = rng.uniform(0.2, 0.8, 2)               # a point inside the board's inner corners
            g = target.corners.reshape(4, 3, 2)
            point = (1 - a) * ((1 - b) * g[0, 0] + b * g[0, 2]) + a * ((1 - b) * g[3, 0] + b * g[3, 2])
        else:
            point = rng.uniform([0.0, 0.0], [w - 1.0, h - 1.0])
        ang = rng.uniform(-np.pi, np.pi)
        kw["shadow"] = Shadow((float(point[0]), float(point[1])), (float(np.cos(ang)), float(np.sin(ang))),
                              float(rng.uniform(*config.shadow_darkening)), float(rng.uniform(*config.shadow_penumbra_px)))
    if "glare" in names:
        square = target.square_px if target is not None else 0.02 * w
        sigma = float(rng.uniform(*config.glare_sigma)) * square
        if target is not None:
            # beside the row: from one circle out on the row's far side from the board (within
            # 75 deg of the way out), until the glare adds at most glare_rim at every circle's rim
            out = target.circles.mean(0) - target.corners.mean(0)
            ang = np.arctan2(out[1], out[0]) + rng.uniform(-1.0, 1.0) * np.radians(75.0)
            u = np.array([np.cos(ang), np.sin(ang)])
            c = target.circles[int(rng.integers(len(target.circles)))]
            peak = float(rng.uniform(*config.glare_peak))
            keep = target.circle_px + sigma * np.sqrt(2.0 * np.log(max(peak / config.glare_rim, 1.0)))
            d = c - target.circles                                   # |d_j + t u| >= keep for every j
            du = d @ u
            disc = du ** 2 - np.sum(d ** 2, axis=1) + keep ** 2
            t = float(np.max(np.where(disc > 0, -du + np.sqrt(np.maximum(disc, 0.0)), 0.0)))
            centre = c + t * u
            kw["glare"] = Glare((float(centre[0]), float(centre[1])), sigma, peak)
        else:
            centre = rng.uniform([0.0, 0.0], [w - 1.0, h - 1.0])
            kw["glare"] = Glare((float(centre[0]), float(centre[1])), sigma, float(rng.uniform(*config.glare_peak)))
    if "vignetting" in names:
        kw["vignetting"] = float(rng.uniform(*config.field_vignetting))
    if "gamma" in names:
        kw["gamma"] = float(rng.uniform(*config.gamma_range))
    if "jpeg" in names:
        kw["jpeg_quality"] = int(config.field_jpeg_quality)
    return FieldDay(**kw)


def shadow_factor(shape, shadow: Shadow) -> np.ndarray:
    """(H, W) float32 light left by ``shadow``: 1 on the lit side, ``1 - darkening`` in the
    shadow, a smoothstep of width ``penumbra_px`` between."""
    h, w = shape[:2]
    nx, ny = shadow.normal
    d = ((np.arange(w, dtype=np.float32)[None, :] - shadow.point[0]) * nx
         + (np.arange(h, dtype=np.float32)[:, None] - shadow.point[1]) * ny)
    if shadow.penumbra_px > 0:
        t = np.clip(d / np.float32(shadow.penumbra_px) + 0.5, 0.0, 1.0)
        t = t * t * (3.0 - 2.0 * t)
    else:
        t = (d > 0).astype(np.float32)
    return (1.0 - np.float32(shadow.darkening) * t).astype(np.float32)


def glare_radiance(shape, glare: Glare) -> np.ndarray:
    """(H, W) float32 radiance the glare spot adds, grey levels."""
    h, w = shape[:2]
    dx2 = (np.arange(w, dtype=np.float32) - glare.centre[0]) ** 2
    dy2 = (np.arange(h, dtype=np.float32) - glare.centre[1]) ** 2
    return (np.float32(glare.peak) * np.exp(-(dy2[:, None] + dx2[None, :]) / np.float32(2.0 * glare.sigma_px ** 2))
            ).astype(np.float32)


def motion_blur_kernel(length_px: float, direction: float) -> np.ndarray:
    """Normalised float32 kernel of a linear motion of ``length_px`` pixels along
    ``direction`` (rad from the image x axis), centred (symmetric about its middle pixel)."""
    half = int(np.ceil(length_px / 2.0)) + 1
    k = np.zeros((2 * half + 1, 2 * half + 1), np.float32)
    n = max(int(np.ceil(length_px * 8)), 1)
    s = ((np.arange(n) + 0.5) / n - 0.5) * length_px           # samples along the path, symmetric
    xs, ys = half + s * np.cos(direction), half + s * np.sin(direction)
    x0, y0 = np.floor(xs).astype(int), np.floor(ys).astype(int)
    fx, fy = xs - x0, ys - y0
    for dx, dy, wgt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        np.add.at(k, (y0 + dy, x0 + dx), wgt.astype(np.float32))
    return k / k.sum()


def jpeg_roundtrip(image: np.ndarray, quality: int) -> np.ndarray:
    """``image`` JPEG-encoded at ``quality`` and decoded (cv2.imencode / imdecode)."""
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise VisionError("cannot JPEG-encode the rendered image")
    return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)


def _field_day_for(config: RenderConfig, camera: Camera, landmarks: LandmarkMap, R_L_B, p_L, rng,
                   field: FieldDay | None) -> FieldDay | None:
    """The frame's conditions: ``field`` as given, else drawn when ``config.conditions`` (from
    a child of ``rng``, so the frame's brightness and noise are those without conditions)."""
    if field is not None or not config.conditions:
        return field
    targets = sheet_targets(camera, landmarks, R_L_B, p_L) if config.aim_conditions else ()
    return draw_field_day(config, camera, rng.spawn(1)[0], targets)


# --------------------------------------------------------------------------- flights
@dataclass(frozen=True)
class RenderReport:
    """What :func:`render_flight` wrote."""

    out_dir: Path
    camera: Camera                      # the camera the images were rendered with
    n_frames: int
    images: tuple[Path, ...]
    frames_csv: Path
    truth_corners_csv: Path
    corners_rendered: int               # (frame, landmark) pairs with all 12 corners in view
    sheets_in_view: int                 # of those, pairs whose whole sheet is in view
    seconds: float


TRUTH_CORNERS_HEADER = ["frame", "landmark_id"] + [f"{a}{k}" for k in range(N_CORNERS) for a in ("u", "v")] + ["sheet_in_view"]


def _poses_from_truth(truth, n: int):
    """(R_L_B (n, 3, 3), p_L (n, 3)) from the simulator's truth."""
    R = getattr(truth, "R_L_B", None)
    p = getattr(truth, "p_L", None)
    if R is None or p is None:
        raise VisionError("render_flight: the simulator truth lacks per-frame R_L_B / p_L")
    R, p = np.asarray(R, float), np.asarray(p, float)
    if R.shape != (n, 3, 3) or p.shape != (n, 3):
        raise VisionError(f"render_flight: truth has R_L_B {R.shape}, p_L {p.shape}; expected one per frame ({n})")
    return R, p


def _truth_landmarks(result) -> LandmarkMap:
    truth = result.truth
    for name in ("landmarks", "landmarks_true", "landmark_map"):
        lm = getattr(truth, name, None)
        if isinstance(lm, LandmarkMap):
            return lm
    return result.flight.landmarks


def render_flight(result, out_dir, config: RenderConfig | None = None, rng=None, progress: bool = True) -> RenderReport:
    """Render every camera frame of a simulated flight into ``out_dir``.

    Parameters
    ----------
    result : fgloc.sim.SimResult
        ``result.flight`` (camera, frames) and ``result.truth`` (per-frame ``R_L_B``
        (n, 3, 3) and ``p_L`` (n, 3) at the frame times, and the true landmark map).
    out_dir : path
        Receives ``images/`` (the file names of ``result.flight.frames`` when it lists
        them, else ``frame_NNNNNN.<image_ext>``), ``frames.csv`` (``fgloc.flight.write_frames``),
        ``truth_corners.csv`` (header ``frame,landmark_id,u0,v0,...,u11,v11,sheet_in_view``)
        and, when ``config.resolution_scale != 1``, the scaled ``camera.yaml``.  With a true
        camera in ``result.truth.camera`` (the simulator's world: lens and mounting errors)
        the frames are rendered through it; with a rolling shutter or an exposure time and
        ``result.truth.path``, by :func:`render_frame_moving` (truth corners at their row's
        time); sheet_in_view is judged at the frame's row-0 pose.
    config : RenderConfig, optional
    rng : seed or Generator, optional
        Brightness and noise of every frame.
    progress : bool
        Show a tqdm bar on stderr.
    """
    from tqdm import tqdm

    from fgloc.atomic import write_bytes, write_text
    from fgloc.flight import Frames, write_camera, write_frames

    config = config or RenderConfig()
    rng = np.random.default_rng(rng)
    t_start = time.perf_counter()
    out_dir = Path(out_dir)
    flight = result.flight
    camera = scale_camera(flight.camera, config.resolution_scale)
    # the true camera (lens, mounting) when the simulator knows one; camera.yaml keeps the nominal
    true_cam = getattr(result.truth, "camera", None)
    camera_true = scale_camera(true_cam, config.resolution_scale) if isinstance(true_cam, Camera) else camera
    sim_path = getattr(result.truth, "path", None)
    t_capture = getattr(result.truth, "t_capture", None)
    moving = (sim_path is not None and t_capture is not None
              and (camera_true.readout_time > 0 or (camera_true.exposure_time or 0.0) > 0))
    pose_at = None
    if moving:
        def pose_at(t):
            st = sim_path.state(t)
            return st.R_L_B, st.p_L
    landmarks = _truth_landmarks(result)
    _check_landmarks(landmarks)
    frames = flight.frames
    if frames is None:
        t = np.asarray(getattr(result.truth, "t"), float)
        frames = Frames(frame=np.arange(len(t)), t=t, file=tuple())
    n = len(frames.frame)
    R_all, p_all = _poses_from_truth(result.truth, n)
    if len(frames.file) == n and all(Path(f).suffix.lower() in (".png", ".jpg", ".jpeg") for f in frames.file):
        files = tuple(frames.file)                       # the names the flight already lists
    else:
        files = tuple(f"frame_{int(k):06d}.{config.image_ext}" for k in frames.frame)
    img_dir = out_dir / "images"
    img_dir.mkdir(parents=True, exist_ok=True)
    lines = [",".join(TRUTH_CORNERS_HEADER)]
    paths, n_corners, n_sheets = [], 0, 0
    for i in tqdm(range(n), desc="render", unit="frame", disable=None if progress else True):
        if moving:
            image, corners = render_frame_moving(camera_true, landmarks, pose_at, float(t_capture[i]), config, rng)
        else:
            image, corners = render_frame(camera_true, landmarks, R_all[i], p_all[i], config, rng)
        path = img_dir / files[i]
        ext = path.suffix.lower()
        params = [cv2.IMWRITE_PNG_COMPRESSION, 1] if ext == ".png" else [cv2.IMWRITE_JPEG_QUALITY, config.jpeg_quality]
        ok, buf = cv2.imencode(ext, image, params)
        if not ok:
            raise VisionError(f"{path}: cannot encode the rendered image")
        write_bytes(path, buf.tobytes())
        paths.append(path)
        for lid in sorted(corners):
            inside = sheet_in_view(camera_true, landmarks, lid, R_all[i], p_all[i])
            n_corners += 1
            n_sheets += int(inside)
            lines.append(",".join([str(int(frames.frame[i])), str(lid)]
                                  + [f"{v:.6f}" for v in corners[lid].ravel()] + [str(int(inside))]))
    frames_out = Frames(frame=np.asarray(frames.frame, int), t=np.asarray(frames.t, float), file=files)
    frames_csv = out_dir / "frames.csv"
    write_frames(frames_out, frames_csv)
    truth_csv = write_text(out_dir / "truth_corners.csv", "\n".join(lines) + "\n")
    if config.resolution_scale != 1.0:
        write_camera(camera, out_dir / "camera.yaml")
    return RenderReport(out_dir, camera, n, tuple(paths), frames_csv, Path(truth_csv), n_corners, n_sheets,
                        time.perf_counter() - t_start)


def read_truth_corners(path) -> dict[tuple[int, int], np.ndarray]:
    """``truth_corners.csv`` -> {(frame, landmark_id): (12, 2) pixels}."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise VisionError(f"{path}: cannot read ({exc})") from None
    if not lines or lines[0].split(",")[:2 + 2 * N_CORNERS] != TRUTH_CORNERS_HEADER[:2 + 2 * N_CORNERS]:
        raise VisionError(f"{path}: line 1: expected header {','.join(TRUTH_CORNERS_HEADER)}")
    out = {}
    for no, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        try:
            key = (int(cells[0]), int(cells[1]))
            uv = np.array([float(c) for c in cells[2:2 + 2 * N_CORNERS]]).reshape(N_CORNERS, 2)
        except (ValueError, IndexError):
            raise VisionError(f"{path}: line {no}: expected frame, landmark_id and 24 numbers") from None
        out[key] = uv
    return out
