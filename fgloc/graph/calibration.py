"""Calibration of a real flight from the flight itself: the coarse time-offset search that
starts the graph's ``T(0)``, and what the solved graph says about each constant.

The coarse search compares what the camera saw with what the autopilot said, over a grid of
offsets, without needing O_LA or the velocity scale:

- attitude: each frame's body orientation from PnP on one landmark's corners (independent of
  the telemetry), ``R_vis``; at the right offset ``A(t + dt) R_vis^T`` is the same rotation
  ``Rz(O_LA)`` at every frame (spec section 1: ``R_L_B = Rz(O_LA)^T A``), so the spread of those
  rotations is smallest there;
- velocity: the vision positions' velocity against the telemetry velocity, through the
  O_LA-free horizontal speed and vertical rate; it sees offset + velocity latency, and starts
  only the latency (alone it is not trusted: gentle flights put its minimum tenths of a
  second off).
Both costs are minimised on a coarse then a fine grid, with a parabola through the best three
fine points.  Only numpy here (PnP through ``fgloc.vision.pnp`` in :func:`vision_poses`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.frames import rot_z
from fgloc.frames import autopilot_A


@dataclass(frozen=True)
class CoarseOffset:
    """offset : s, the best offset (attitude cue, else velocity cue); latency : s, velocity
    cue minus attitude cue when both are determined (else 0); frames : frames used;
    attitude_cue, velocity_cue : s or None (not determined)."""

    offset: float
    latency: float
    frames: int
    attitude_cue: float | None
    velocity_cue: float | None


def vision_poses(frame_idx, corners_px, landmark_yaw, landmark_p, corners_own, camera, A_guess,
                 max_frames: int = 600):
    """Telemetry-free body poses from PnP: one detection per frame (the first), at most
    ``max_frames`` frames evenly spread.

    frame_idx (m,), corners_px (m, c, 2), landmark_yaw (m,), landmark_p (m, 3) corner 0 in L,
    corners_own (c, 3); A_guess (m, 3, 3) the autopilot A near each frame (only to pick the
    IPPE candidate whose gravity agrees).  Returns (frames (j,), R_L_B (j, 3, 3), p_L (j, 3)).
    """
    from fgloc.graph.initialise import vision_pose

    first = np.flatnonzero(np.r_[True, np.diff(frame_idx) != 0])
    if len(first) > max_frames:
        first = first[np.unique(np.linspace(0, len(first) - 1, max_frames).astype(int))]
    R_bc, t_bc = np.asarray(camera.R_body_camera, float), np.asarray(camera.t_body_camera, float)
    frames, Rs, ps = [], [], []
    for i in first:
        r = vision_pose(corners_px[i], corners_own, float(landmark_yaw[i]), A_guess[i], camera)
        if r is None:
            continue
        R, t_C, _ = r
        v_B = R_bc @ t_C + t_bc
        frames.append(int(frame_idx[i]))
        Rs.append(R)
        ps.append(landmark_p[i] - R @ v_B)
    return np.asarray(frames, int), np.asarray(Rs, float).reshape(-1, 3, 3), np.asarray(ps, float).reshape(-1, 3)


#: s; a velocity cue further than this from the attitude cue is not taken as a latency.
MAX_LATENCY = 0.3
#: A cost minimum counts as found when it lies this share below the grid's median cost, the
#: costs spread by more than MIN_SPREAD (their units squared: rad^2, (m/s)^2) and it is not on
#: the grid's edge.
MIN_CONTRAST = 0.3
MIN_SPREAD = 1e-9


def _grid_min(cost, centre: float, half: float, step: float):
    """Minimum of ``cost`` over ``centre +- half``: a grid of ``max(step, half / 40)``, then
    ``step`` around its best point, then a parabola.  Returns (x, curvature), the curvature
    nan when the minimum is not clear (flat cost, or not :data:`MIN_CONTRAST` below the
    median)."""
    coarse = max(step, half / 40.0)
    g = centre + np.arange(-half, half + 0.5 * coarse, coarse)
    c = np.array([cost(x) for x in g])
    med = float(np.nanmedian(c))
    i = int(np.nanargmin(c)) if np.any(np.isfinite(c)) else 0
    if (not np.isfinite(med) or np.nanmax(c) - np.nanmin(c) < MIN_SPREAD
            or np.nanmin(c) > (1.0 - MIN_CONTRAST) * med or i in (0, len(g) - 1)):
        return centre, float("nan")
    best = g[i]
    f = best + np.arange(-2 * coarse, 2 * coarse + 0.5 * step, step)
    cf = np.array([cost(x) for x in f])
    j = int(np.nanargmin(cf))
    if 0 < j < len(f) - 1:
        y0, y1, y2 = cf[j - 1:j + 2]
        den = y0 - 2 * y1 + y2
        if den > 0:
            return float(f[j] + 0.5 * step * (y0 - y2) / den), float(den / step**2)
    return float(f[j]), float("nan")


def coarse_time_offset(track, t_frames, vis_frames, R_vis, p_vis, offset0: float, search_range: float,
                       step: float) -> CoarseOffset:
    """The coarse camera - telemetry offset (see module doc).

    track : :class:`fgloc.align.TelemetryTrack`; t_frames (n,) camera times of all frames;
    vis_frames (j,) indices into them with vision poses R_vis (j, 3, 3), p_vis (j, 3);
    offset0 : s, the declared offset (search centre).
    """
    t = np.asarray(t_frames, float)[vis_frames]
    # only frames inside the telemetry span at every offset searched (clamping would fake a cost)
    keep = (t + offset0 - search_range >= track.t[0]) & (t + offset0 + search_range <= track.t[-1])
    if keep.sum() < max(5, 0.5 * len(t)):                 # a short log: search less far
        room = np.minimum(t + offset0 - track.t[0], track.t[-1] - t - offset0)
        search_range = max(0.0, min(search_range, float(np.quantile(room, 0.5)) if len(room) else 0.0))
        keep = (t + offset0 - search_range >= track.t[0]) & (t + offset0 + search_range <= track.t[-1])
    t, R_vis, p_vis = t[keep], R_vis[keep], p_vis[keep]
    if len(t) < 5 or search_range <= 0:
        return CoarseOffset(offset0, 0.0, len(t), None, None)

    def att_cost(dt):
        R_ned_frd, _ = track.attitude(t + dt)
        D = autopilot_A(R_ned_frd) @ np.swapaxes(R_vis, 1, 2)         # ~ Rz(O_LA) at the right dt
        mean = D.mean(axis=0)
        return 3.0 - float(np.sum(mean * mean))

    att, att_curv = _grid_min(att_cost, offset0, search_range, step)

    vel = vel_curv = None
    if len(t) >= 7:
        tc = 0.5 * (t[2:] + t[:-2])
        v_vis = (p_vis[2:] - p_vis[:-2]) / (t[2:] - t[:-2])[:, None]
        ok = (t[2:] - t[:-2]) < 1.0                                    # neighbours close in time
        if ok.sum() >= 5:
            tc, v_vis = tc[ok], v_vis[ok]
            sp_vis = np.hypot(v_vis[:, 0], v_vis[:, 1])

            def vel_cost(dt):
                v = track.velocity(tc + dt)
                r = np.concatenate([np.hypot(v[:, 0], v[:, 1]) - sp_vis, -v[:, 2] - v_vis[:, 2]])
                return float(np.mean(np.minimum(r * r, 0.25)))           # robust: 0.5 m/s cap

            vel, vel_curv = _grid_min(vel_cost, offset0, search_range, step)
    att_ok = np.isfinite(att_curv)
    vel_ok = vel is not None and np.isfinite(vel_curv)
    # The velocity cue alone is not trusted for the offset: on gentle flights (a hover, straight
    # lanes) its minimum sits tenths of a second off (it also sees the velocity latency); it
    # only starts the latency, next to an attitude cue.
    offset = att if att_ok else offset0
    latency = float(vel - att) if att_ok and vel_ok and abs(vel - att) < MAX_LATENCY else 0.0
    return CoarseOffset(float(offset), latency, len(t), att if att_ok else None, vel if vel_ok else None)


def landmark_yaws(landmark_ids, landmarks_by_id) -> np.ndarray:
    """Yaw (m,) of each detection's landmark."""
    return np.array([landmarks_by_id[int(i)].yaw for i in landmark_ids], float)


def offsets_in_L(landmark_ids, landmarks_by_id, corners_own, yaw_offsets=0.0) -> np.ndarray:
    """Each detection's corner offsets from corner 0 in L, (m, c, 3): ``Rz(yaw) c_i``, the
    landmarks' yaws turned by ``yaw_offsets`` (m,) rad."""
    yaw = landmark_yaws(landmark_ids, landmarks_by_id) + yaw_offsets
    return np.einsum("mij,cj->mci", rot_z(yaw), np.asarray(corners_own, float))


# --------------------------------------------------------------------------- an earlier run's calibration
#: summary.json ``calibration`` (spec section 5): the scalar constants, and the vectors with their lengths.
_START_SCALARS = ("time_offset", "velocity_latency", "readout_time", "landmark_alignment_angle")
_START_VECTORS = {"camera_misalignment": 3}
#: Bounds of a plausible constant (generous; a value beyond is an edit or damage).
_START_BOUND = 1e6


def check_start(start: dict, source) -> dict:
    """``start`` (an earlier run's summary.json ``calibration``, with ``landmark_alignment_angle``
    and ``_sigma`` beside it) when every constant the fixed-lag smoother takes from it is
    well formed: numbers where numbers belong (finite, sigmas >= 0), vectors of their length,
    the lens with all of fx..p2.  Else :class:`~fgloc.errors.FglocError` naming ``source`` and
    the key."""
    from fgloc.camera import INTRINSICS
    from fgloc.errors import FglocError

    def bad(key, what, value):
        shown = repr(value)
        return FglocError(f"{source}: calibration.{key}: expected {what}, got "
                          f"{shown if len(shown) <= 40 else shown[:37] + '...'}")

    def number(key, value, sigma=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) \
                or abs(value) > _START_BOUND:
            raise bad(key, "a finite number", value)
        if sigma and value < 0:
            raise bad(key, "a sigma >= 0", value)
        return float(value)

    def vector(key, value, n, sigma=False):
        if not isinstance(value, list) or len(value) != n:
            raise bad(key, f"a list of {n} numbers", value)
        return [number(f"{key}[{i}]", v, sigma) for i, v in enumerate(value)]

    for name in _START_SCALARS:
        for key, sigma in ((name, False), (f"{name}_sigma", True)):
            if key in start and not (sigma and start[key] is None):     # a null sigma: not carried
                number(key, start[key], sigma)
    for name, n in _START_VECTORS.items():
        for key, sigma in ((name, False), (f"{name}_sigma", True)):
            if key in start:
                vector(key, start[key], n, sigma)
    for key, sigma in (("intrinsics", False), ("intrinsics_sigma", True)):
        if key not in start:
            continue
        lens = start[key]
        if not isinstance(lens, dict):
            raise bad(key, f"a mapping of {', '.join(INTRINSICS)}", lens)
        missing = [k for k in INTRINSICS if k not in lens]
        if missing:
            raise bad(key, f"a mapping of {', '.join(INTRINSICS)} (missing {missing[0]})", lens)
        for k in INTRINSICS:
            number(f"{key}.{k}", lens[k], sigma)
        if not sigma and not (lens["fx"] > 0 and lens["fy"] > 0):
            raise bad(key, "positive focal lengths fx, fy", lens)
    for key, n in (("landmark_offsets", 3), ("landmark_yaw_offsets", 1)):
        offsets = start.get(key)
        if offsets is None:
            continue
        if not isinstance(offsets, dict):
            raise bad(key, "a mapping of landmark id to offset", offsets)
        for i, v in offsets.items():
            if n == 1:
                number(f"{key}.{i}", v)
            else:
                vector(f"{key}.{i}", v, n)
    return start
