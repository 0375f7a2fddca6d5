"""Landmark planning (thesis section 7.1): where, and how often along a
planned path, at least three landmarks are *fully* in view of the camera, and which spacing
of the thesis's staggered pattern keeps three in view at a given altitude.

Visibility is the simulator's rule, :func:`fgloc.sim.sensors.visible_sets` (the whole A3
sheet at least ``min_depth`` in front of the camera and inside the image, undistorted
pinhole), applied here to every query pose.  Only numpy here (the figure is
:func:`fgloc.sweep.plots.plot_coverage`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fgloc.config import config_path, load_section
from fgloc.errors import FglocError
from fgloc.flightdata import Camera, Landmark, LandmarkMap
from fgloc.sim.layouts import staggered_positions


#: Bounds of the work one plan may ask for (the map is evaluated point by point): beyond them
#: the request is refused with one line instead of running for hours or exhausting memory.
MAX_MAP_POINTS = 4e6
MAX_PATH_SAMPLES = 1e6
#: Metres: the highest altitude a plan is made for (fgloc.flight.PLAUSIBLE camera_distance).
MAX_ALTITUDE = 1e4


@dataclass(frozen=True)
class PlanConfig:
    """The ``plan:`` section of ``configs/plan.yaml`` (defaults equal it).

    min_visible : landmarks that must be fully in view (thesis section 7.1: three).
    grid_step : metres between coverage-map points; margin : metres added around the layout.
    yaw_deg : heading of the body x axis from X_L (counter-clockwise, degrees) for the map and
        the spacing suggestion; 90 flies along +Y_L like the thesis's flight.
    min_depth, border_px : the simulator's visibility rule (``detection`` section).
    lateral_offset : X_L offset of the odd ids in the suggested staggered pattern, metres
        (thesis Figure 7.1: 1 m).
    spacing_step, spacing_max : metres, the candidate spacings tried.
    tilt_deg : the suggestion must also hold with the body rolled and pitched by +-this
        (degrees; wind and manoeuvres), as well as level.
    path_step : seconds between path samples evaluated (a path is resampled linearly).
    """

    min_visible: int = 3
    grid_step: float = 0.05
    margin: float = 1.0
    yaw_deg: float = 90.0
    min_depth: float = 0.1
    border_px: float = 0.0
    lateral_offset: float = 1.0
    spacing_step: float = 0.01
    spacing_max: float = 4.0
    tilt_deg: float = 5.0
    path_step: float = 0.2


def load_plan_config(path: str | Path | None = None) -> PlanConfig:
    """The ``plan:`` section of ``path`` (default: the bundled ``configs/plan.yaml``)."""
    from fgloc.errors import ConfigError
    p = config_path(path if path is not None else "plan.yaml")
    cfg = load_section(PlanConfig, p, "plan")
    for key, ok in (("min_visible", cfg.min_visible >= 1), ("grid_step", cfg.grid_step > 0),
                    ("margin", cfg.margin >= 0), ("min_depth", cfg.min_depth > 0),
                    ("spacing_step", cfg.spacing_step > 0), ("spacing_max", cfg.spacing_max > cfg.spacing_step),
                    ("tilt_deg", 0 <= cfg.tilt_deg < 45), ("path_step", cfg.path_step > 0)):
        if not ok:
            raise ConfigError(f"{p}: plan.{key}: value {getattr(cfg, key)!r} out of range")
    return cfg


def thesis_camera(path: str | Path | None = None) -> Camera:
    """The simulator's camera (``simulation.camera`` of thesis_sim.yaml, or of ``path``)."""
    from fgloc.sim import load_sim_config, make_camera
    return make_camera(load_sim_config(path).camera)


def plan_camera(landmarks_path, camera_path=None) -> tuple[Camera, str]:
    """The camera to plan with, and where it came from: ``camera_path`` when given, else the
    flight's camera.yaml beside the landmarks.yaml, else :func:`thesis_camera`."""
    from fgloc.flight import read_camera
    if camera_path is not None:
        return read_camera(camera_path), str(camera_path)
    beside = Path(landmarks_path).with_name("camera.yaml")
    if beside.is_file():
        return read_camera(beside), str(beside)
    return thesis_camera(), "the thesis camera"


def level_attitude(yaw: float, roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """R_L_B (3, 3) of a body with heading ``yaw`` (rad, body x from X_L about Z_L) rolled
    and pitched by small angles (rad, Z-Y-X)."""
    from fgloc.frames import euler_zyx_to_matrix
    return np.asarray(euler_zyx_to_matrix(roll, pitch, yaw), float)


def visible_counts(camera: Camera, landmarks: LandmarkMap, p_L, R_L_B, min_depth: float = 0.1,
                   border_px: float = 0.0) -> np.ndarray:
    """Landmarks fully in view from each pose (the simulator's rule,
    :func:`fgloc.sim.sensors.visible_sets`), (n,) int.

    Parameters
    ----------
    p_L : (n, 3) body origin in L, metres; R_L_B : (n, 3, 3), or (3, 3) for every pose
    """
    from fgloc.sim.sensors import visible_sets

    p_L = np.atleast_2d(np.asarray(p_L, float))
    R = np.asarray(R_L_B, float)
    R = np.broadcast_to(R, (len(p_L), 3, 3)) if R.ndim == 2 else R
    out = np.zeros(len(p_L), int)
    if not landmarks.landmarks or not len(p_L):
        return out
    chunk = max(1, 20000 // len(landmarks.landmarks))     # bounds the (n, m, 4, 3) work arrays
    for a in range(0, len(p_L), chunk):
        out[a:a + chunk] = [len(ids) for ids in visible_sets(camera, landmarks, R[a:a + chunk], p_L[a:a + chunk],
                                                             min_depth, border_px)]
    return out


@dataclass(frozen=True)
class PathCoverage:
    """A planned path's coverage: samples ``t`` (n,) s, ``p_L`` (n, 3), ``counts`` (n,) of
    landmarks fully in view; ``share`` of samples with >= min_visible; ``longest_gap_s`` /
    ``longest_gap_m``: the longest stretch (time, distance along the path) below it."""

    t: np.ndarray
    p_L: np.ndarray
    counts: np.ndarray
    share: float
    longest_gap_s: float
    longest_gap_m: float


@dataclass(frozen=True)
class Coverage:
    """The coverage map at ``altitude`` (m) and heading ``yaw`` (rad): ``x`` (nx,), ``y``
    (ny,) grid in L, ``counts`` (ny, nx) landmarks fully in view, ``share_layout``: share of
    the grid points over the layout's extent (the sheets' bounding box) with >= min_visible;
    ``area_m2``: the area with >= min_visible; ``path``: :class:`PathCoverage` or None."""

    landmarks: LandmarkMap
    altitude: float
    yaw: float
    x: np.ndarray
    y: np.ndarray
    counts: np.ndarray
    min_visible: int
    share_layout: float
    area_m2: float
    path: PathCoverage | None = None


def coverage_map(landmarks: LandmarkMap, camera: Camera, altitude: float, config: PlanConfig | None = None,
                 yaw: float | None = None, progress: bool = False) -> Coverage:
    """Count the landmarks fully in view from a level body at ``altitude`` over a grid
    covering the layout (plus ``margin``), heading ``yaw`` (rad, default ``yaw_deg``)."""
    from tqdm import tqdm

    from fgloc.sim.layouts import layout_extent

    cfg = config or PlanConfig()
    if not 0 < altitude <= MAX_ALTITUDE:
        raise ValueError(f"coverage_map: altitude must be in (0, {MAX_ALTITUDE:g}] metres, got {altitude!r}")
    yaw = math.radians(cfg.yaw_deg) if yaw is None else float(yaw)
    lo, hi = layout_extent(landmarks)
    n_x = (hi[0] - lo[0] + 2 * cfg.margin) / cfg.grid_step + 1
    n_y = (hi[1] - lo[1] + 2 * cfg.margin) / cfg.grid_step + 1
    if not n_x * n_y <= MAX_MAP_POINTS:
        raise FglocError(f"coverage map: the layout spans {hi[0] - lo[0]:.6g} x {hi[1] - lo[1]:.6g} m; at plan.grid_step "
                         f"{cfg.grid_step:g} m that is {n_x * n_y:.3g} grid points, more than {MAX_MAP_POINTS:g} "
                         "(raise plan.grid_step)")
    x = np.arange(lo[0] - cfg.margin, hi[0] + cfg.margin + 1e-9, cfg.grid_step)
    y = np.arange(lo[1] - cfg.margin, hi[1] + cfg.margin + 1e-9, cfg.grid_step)
    R = level_attitude(yaw)
    counts = np.zeros((len(y), len(x)), int)
    for i in tqdm(range(len(y)), desc="coverage", unit="row", disable=not progress or None, leave=False):
        p = np.column_stack([x, np.full(len(x), y[i]), np.full(len(x), float(altitude))])
        counts[i] = visible_counts(camera, landmarks, p, R, cfg.min_depth, cfg.border_px)
    inside = ((x[None, :] >= lo[0]) & (x[None, :] <= hi[0])) & ((y[:, None] >= lo[1]) & (y[:, None] <= hi[1]))
    ok = counts >= cfg.min_visible
    share = float(ok[inside].mean()) if inside.any() else 0.0
    return Coverage(landmarks=landmarks, altitude=float(altitude), yaw=yaw, x=x, y=y, counts=counts,
                    min_visible=cfg.min_visible, share_layout=share, area_m2=float(ok.sum() * cfg.grid_step ** 2))


def _headings(p_L: np.ndarray, default: float) -> np.ndarray:
    d = np.diff(p_L[:, :2], axis=0)
    moving = np.hypot(d[:, 0], d[:, 1]) > 1e-6
    yaw = np.full(len(p_L), default)
    last = default
    for k in range(len(p_L)):
        j = min(k, len(d) - 1)
        if len(d) and moving[j]:
            last = math.atan2(d[j, 1], d[j, 0])
        yaw[k] = last
    return yaw


def path_coverage(landmarks: LandmarkMap, camera: Camera, t, p_L, R_L_B=None, config: PlanConfig | None = None) -> PathCoverage:
    """Coverage along a planned path: ``t`` (n,) s, ``p_L`` (n, 3) m, ``R_L_B`` (n, 3, 3) or
    None (then level, heading along the direction of travel, as the thesis's flight flies),
    resampled every ``path_step`` seconds."""
    cfg = config or PlanConfig()
    t = np.asarray(t, float)
    p_L = np.asarray(p_L, float)
    if len(t) < 1:
        raise ValueError("path_coverage: the path has no samples")
    n_samples = (t[-1] - t[0]) / cfg.path_step + 1
    if not n_samples <= MAX_PATH_SAMPLES:
        raise FglocError(f"path: {t[-1] - t[0]:.6g} s long; at plan.path_step {cfg.path_step:g} s that is "
                         f"{n_samples:.3g} samples, more than {MAX_PATH_SAMPLES:g} (raise plan.path_step)")
    ts = np.arange(t[0], t[-1] + 1e-9, cfg.path_step) if t[-1] > t[0] else t[:1]
    ps = np.column_stack([np.interp(ts, t, p_L[:, i]) for i in range(3)])
    if R_L_B is None:
        Rs = np.stack([level_attitude(a) for a in _headings(ps, math.radians(cfg.yaw_deg))])
    else:
        idx = np.clip(np.searchsorted(t, ts, side="right") - 1, 0, len(t) - 1)
        Rs = np.asarray(R_L_B, float)[idx]                   # hold the last attitude (no slerp needed)
    counts = visible_counts(camera, landmarks, ps, Rs, cfg.min_depth, cfg.border_px)
    ok = counts >= cfg.min_visible
    seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(ps, axis=0), axis=1))]
    gap_s = gap_m = 0.0
    start = None
    for k in range(len(ts) + 1):
        bad = k < len(ts) and not ok[k]
        if bad and start is None:
            start = k
        if not bad and start is not None:
            end = min(k, len(ts) - 1)
            gap_s = max(gap_s, ts[end] - ts[start] if k < len(ts) else ts[-1] - ts[start] + cfg.path_step)
            gap_m = max(gap_m, seg[end] - seg[start])
            start = None
    return PathCoverage(t=ts, p_L=ps, counts=counts, share=float(ok.mean()), longest_gap_s=float(gap_s),
                        longest_gap_m=float(gap_m))


def staggered_map(spacing: float, n: int, lateral_offset: float, like: LandmarkMap | None = None) -> LandmarkMap:
    """The thesis pattern (Figure 7.1) at ``spacing``: ``n`` landmarks, yaw 0."""
    pos = staggered_positions(n, spacing, lateral_offset)
    return LandmarkMap(square_size=like.square_size if like else 0.07, squares=like.squares if like else (4, 5),
                       id_bits=max(like.id_bits if like else 4, int(math.ceil(math.log2(max(n, 2))))),
                       landmarks=tuple(Landmark(id=i, position=p, yaw=0.0) for i, p in enumerate(pos)))


@dataclass(frozen=True)
class SpacingSuggestion:
    """``spacing`` (m): the largest tried spacing of the staggered pattern at which every
    point of the flight line (midway between the two columns, heading ``yaw_deg``) sees at
    least ``min_visible`` sheets fully, level and tilted by +-``tilt_deg``; None if none
    does.  ``level_spacing``: the same without tilt.  ``lateral_tolerance`` (m): how far the
    body may stray sideways from the line, level, keeping them at ``spacing``.
    ``footprint`` (m, m): the ground the image covers at this altitude (across, along track)."""

    altitude: float
    spacing: float | None
    level_spacing: float | None
    lateral_tolerance: float | None
    footprint: tuple[float, float]
    min_visible: int
    tilt_deg: float
    lateral_offset: float


def _line_samples(camera, spacing, altitude, cfg, like, dx: float = 0.0):
    """A staggered layout long enough around one period of the flight line, and the line's
    samples over that period (every 2.5 mm: the count changes where a sheet edge meets the
    image edge, and windows where it dips are ~1 cm wide)."""
    along = altitude * camera.image_size[1] / float(np.asarray(camera.K)[1, 1])
    n = 2 * int(math.ceil((2.0 * along + 2.0) / spacing)) + 6
    lm = staggered_map(spacing, n, cfg.lateral_offset, like)
    y0 = (n // 4) * spacing
    ys = y0 + np.arange(0.0, spacing, 0.0025)
    p = np.column_stack([np.full(len(ys), cfg.lateral_offset / 2.0 + dx), ys, np.full(len(ys), altitude)])
    return lm, p


def min_count_along(camera: Camera, landmarks: LandmarkMap, p_L, R_L_B, min_depth: float = 0.1,
                    border_px: float = 0.0) -> int:
    """The fewest landmarks fully in view over densely sampled poses ``p_L`` (n, 3) with one
    attitude ``R_L_B`` (3, 3), cheaply: the vectorised pinhole test splits the samples into
    runs with the same candidate sheets, and the simulator's full rule is applied at the
    middle of each run (its extra test, the distorted inner corners, never rejects a sheet
    the pinhole test accepts under barrel distortion)."""
    from fgloc.sim.layouts import sheet_outlines_L
    from fgloc.sim.sensors import sheets_in_pinhole_view

    p_L = np.atleast_2d(np.asarray(p_L, float))
    R = np.broadcast_to(np.asarray(R_L_B, float), (len(p_L), 3, 3))
    cand = sheets_in_pinhole_view(camera, sheet_outlines_L(landmarks), R, p_L, min_depth, border_px)
    change = np.r_[True, np.any(cand[1:] != cand[:-1], axis=1)]
    starts = np.flatnonzero(change)
    ends = np.r_[starts[1:], len(p_L)]
    mids = (starts + ends - 1) // 2
    return int(visible_counts(camera, landmarks, p_L[mids], R[0], min_depth, border_px).min())


def _line_ok(camera, spacing, altitude, cfg, like, tilts, dx: float = 0.0) -> bool:
    lm, p = _line_samples(camera, spacing, altitude, cfg, like, dx)
    yaw = math.radians(cfg.yaw_deg)
    for roll, pitch in tilts:
        if min_count_along(camera, lm, p, level_attitude(yaw, roll, pitch), cfg.min_depth,
                           cfg.border_px) < cfg.min_visible:
            return False
    return True


def suggest_spacing(camera: Camera, altitude: float, config: PlanConfig | None = None,
                    like: LandmarkMap | None = None) -> SpacingSuggestion:
    """The largest spacing (multiple of ``spacing_step`` up to ``spacing_max``) of the thesis's
    staggered pattern that keeps ``min_visible`` landmarks fully in view along its flight
    line at ``altitude``; see :class:`SpacingSuggestion`.  ``like`` gives the sheet design."""
    cfg = config or PlanConfig()
    tlt = math.radians(cfg.tilt_deg)
    tilts = [(0.0, 0.0)] + ([(r, p) for r in (-tlt, 0.0, tlt) for p in (-tlt, 0.0, tlt) if (r, p) != (0.0, 0.0)]
                            if tlt > 0 else [])
    cands = np.round(np.arange(cfg.spacing_step, cfg.spacing_max + 1e-9, cfg.spacing_step), 9)

    def largest(tilt_set):
        # coarse-to-fine: the largest of every 10th candidate that passes, then the finer
        # candidates just above it (visibility along the line is not monotonic in the spacing)
        coarse = cands[9::10] if len(cands) >= 10 else cands
        best = None
        for s in coarse[::-1]:
            if _line_ok(camera, float(s), altitude, cfg, like, tilt_set):
                best = float(s)
                break
        if best is None:
            for s in cands[cands < (coarse[0] if len(coarse) else np.inf) - 1e-12][::-1]:
                if _line_ok(camera, float(s), altitude, cfg, like, tilt_set):
                    return float(s)
            return None
        for s in cands[(cands > best + 1e-12) & (cands < best + 10 * cfg.spacing_step - 1e-12)][::-1]:
            if _line_ok(camera, float(s), altitude, cfg, like, tilt_set):
                return float(s)
        return best

    level = largest([(0.0, 0.0)])
    full = None
    if level is not None:                 # tilted poses only below the level answer
        for s in cands[cands <= level + 1e-12][::-1]:
            if _line_ok(camera, float(s), altitude, cfg, like, tilts):
                full = float(s)
                break
    tol = None
    if full is not None:
        tol = 0.0
        for dx in np.arange(cfg.grid_step, 5.0, cfg.grid_step):
            if not all(_line_ok(camera, full, altitude, cfg, like, [(0.0, 0.0)], sgn * dx) for sgn in (-1.0, 1.0)):
                break
            tol = float(dx)
    w, h = camera.image_size
    K = np.asarray(camera.K, float)
    # footprint of the image on the ground, level: across track = image x (body y), along = image y
    across = altitude * (w / K[0, 0])
    along = altitude * (h / K[1, 1])
    return SpacingSuggestion(altitude=float(altitude), spacing=full, level_spacing=level, lateral_tolerance=tol,
                             footprint=(float(across), float(along)), min_visible=cfg.min_visible,
                             tilt_deg=cfg.tilt_deg, lateral_offset=cfg.lateral_offset)


@dataclass
class PlanReport:
    coverage: Coverage
    suggestion: SpacingSuggestion
    lines: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        c, s = self.coverage, self.suggestion
        d: dict[str, Any] = {
            "altitude": c.altitude, "yaw_deg": math.degrees(c.yaw), "min_visible": c.min_visible,
            "share_of_layout_with_min_visible": c.share_layout, "area_m2_with_min_visible": c.area_m2,
            "max_in_view": int(c.counts.max()),
            "suggested_spacing": s.spacing, "suggested_spacing_level": s.level_spacing,
            "lateral_tolerance": s.lateral_tolerance, "tilt_deg": s.tilt_deg, "lateral_offset": s.lateral_offset,
            "footprint_across_along": list(s.footprint),
        }
        if c.path is not None:
            d["path"] = {"samples": int(len(c.path.t)), "share_with_min_visible": c.path.share,
                         "longest_gap_s": c.path.longest_gap_s, "longest_gap_m": c.path.longest_gap_m}
        return d


def plan_landmarks(landmarks: LandmarkMap, altitude: float, camera: Camera | None = None,
                   config: PlanConfig | None = None, path=None, yaw: float | None = None,
                   progress: bool = False) -> PlanReport:
    """The whole planning answer: coverage map at ``altitude``, the path's coverage when
    ``path`` = (t (n,), p_L (n, 3), R_L_B (n, 3, 3) or None) is given, and a spacing
    suggestion for this altitude and camera (default: the thesis camera)."""
    cfg = config or PlanConfig()
    camera = camera if camera is not None else thesis_camera()
    cov = coverage_map(landmarks, camera, altitude, cfg, yaw, progress)
    if path is not None:
        pc = path_coverage(landmarks, camera, *path, config=cfg)
        cov = replace(cov, path=pc)
    sug = suggest_spacing(camera, altitude, cfg, like=landmarks)
    k = cfg.min_visible
    lines = [f"layout: {len(landmarks.landmarks)} landmarks; camera {camera.image_size[0]}x{camera.image_size[1]} px, "
             f"footprint {sug.footprint[0]:.2f} m across x {sug.footprint[1]:.2f} m along track at {altitude:g} m",
             f"coverage at {altitude:g} m, heading {math.degrees(cov.yaw):.0f} deg from X_L (body x, counter-clockwise "
             f"about Z_L): >= {k} landmarks fully in view over "
             f"{100 * cov.share_layout:.1f} % of the layout's extent ({cov.area_m2:.2f} m^2); at most "
             f"{int(cov.counts.max())} at once"]
    if cov.path is not None:
        pc = cov.path
        lines.append(f"path: >= {k} in view at {100 * pc.share:.1f} % of {len(pc.t)} samples; longest stretch "
                     f"below: {pc.longest_gap_s:.1f} s / {pc.longest_gap_m:.2f} m")
    if sug.spacing is None:
        lines.append(f"spacing: no staggered spacing keeps {k} landmarks in view at {altitude:g} m "
                     f"(lateral offset {sug.lateral_offset:g} m) with this camera")
    else:
        lines.append(f"suggested spacing (staggered, lateral offset {sug.lateral_offset:g} m): {sug.spacing:.2f} m "
                     f"(level: {sug.level_spacing:.2f} m; holds with +-{sug.tilt_deg:g} deg roll/pitch); "
                     f"lateral tolerance {sug.lateral_tolerance:.2f} m")
    return PlanReport(coverage=cov, suggestion=sug, lines=lines)
