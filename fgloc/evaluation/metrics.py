"""Trajectory error metrics: association, per-axis and absolute errors, relative error,
orientation error, NEES and 3-sigma consistency.

Conventions
-----------
- Errors are *estimate minus reference* (the sign of the thesis's error plots, Fig. 6.10, 7.5).
- Per-axis position errors are in the reference's frame (L for a flight's groundtruth.csv).
- Euler errors are in the order (roll, pitch, yaw) -- the order of ``Trajectory.rpy`` and of
  the spec's trajectory.csv columns -- each wrapped into [-180, 180) degrees.  The thesis's
  tables list them yaw, pitch, roll; pick the columns, do not assume the order.
- Association and APE follow ``evo`` (``sync.associate_trajectories`` with ``max_diff``,
  ``metrics.APE`` with ``PoseRelation.translation_part``) so ``fgloc evaluate`` reproduces
  ``evo_ape`` figures; the test suite checks this on real trajectories.

Only numpy (and the standard library) is imported here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fgloc.evaluation.alignment import Alignment, align as _align
from fgloc.frames import matrix_to_euler_zyx, matrix_to_quat, quat_to_matrix, slerp, wrap_angle
from fgloc.stats import chi2_cdf, chi2_ppf  # noqa: F401  (re-exported; one implementation in fgloc.stats)


# --------------------------------------------------------------------------- statistics
@dataclass(frozen=True)
class ErrorStats:
    """Summary of a vector of non-negative errors (the statistics ``evo`` prints)."""

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    sse: float
    n: int

    def as_dict(self) -> dict[str, float]:
        return {k: (int(v) if k == "n" else float(v)) for k, v in self.__dict__.items()}


def error_stats(errors: np.ndarray) -> ErrorStats:
    """:class:`ErrorStats` of ``errors`` (n,), NaN entries ignored; NaN stats when empty."""
    e = np.asarray(errors, dtype=float).ravel()
    e = e[np.isfinite(e)]
    if e.size == 0:
        nan = float("nan")
        return ErrorStats(nan, nan, nan, nan, nan, nan, nan, 0)
    return ErrorStats(rmse=math.sqrt(float(np.mean(e * e))), mean=float(np.mean(e)),
                      median=float(np.median(e)), std=float(np.std(e)), min=float(np.min(e)),
                      max=float(np.max(e)), sse=float(np.sum(e * e)), n=int(e.size))


# --------------------------------------------------------------------------- association
def _check_sorted(t: np.ndarray, name: str) -> np.ndarray:
    t = np.asarray(t, dtype=float).ravel()
    if t.size and not np.all(np.diff(t) >= 0):
        raise ValueError(f"associate: {name} must be sorted in time (non-decreasing)")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"associate: {name} contains NaN or infinite times")
    return t


def _nearest_within(stamps_1: np.ndarray, stamps_2: np.ndarray, max_diff: float) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``stamps_1`` the index of the closest of the sorted ``stamps_2`` within
    ``max_diff``; ties go to the earlier stamp (``evo.core.sync.matching_time_indices``)."""
    if stamps_2.size == 0 or stamps_1.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    upper = np.minimum(np.searchsorted(stamps_2, stamps_1, side="right"), stamps_2.size - 1)
    diff_ub = stamps_2[upper] - stamps_1
    diff_lb = np.where(upper > 0, stamps_1 - stamps_2[np.maximum(upper - 1, 0)], np.inf)
    take_ub = (diff_ub <= max_diff) & (diff_ub < diff_lb)
    take_lb = ~take_ub & (diff_lb <= max_diff) & (diff_lb <= diff_ub)
    in_range = (stamps_1 >= stamps_2[0] - max_diff) & (stamps_1 <= stamps_2[-1] + max_diff)
    keep = in_range & (take_ub | take_lb)
    i1 = np.flatnonzero(keep)
    i2 = np.where(take_ub, upper, upper - 1)[keep]
    return i1, i2.astype(int)


def associate(t_ref: np.ndarray, t_est: np.ndarray, max_dt: float = 0.01,
              interpolate: bool = False, offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Pair reference and estimate samples by time.

    Parameters
    ----------
    t_ref : ndarray of shape (n_ref,), seconds, sorted
    t_est : ndarray of shape (n_est,), seconds, sorted
    max_dt : float, seconds
        Nearest-time mode: the largest allowed |t_ref - t_est|.  Interpolation mode: the
        largest distance from an estimate time to *each* of the two reference samples that
        bracket it (so the reference is interpolated across gaps up to ``2 max_dt``).
    interpolate : bool
        False: nearest-time association exactly as ``evo.core.sync.associate_trajectories``
        (the shorter trajectory's samples each look up their nearest partner; a sample of the
        longer one can be used twice).  True: every estimate time inside the reference gets a
        *fractional* reference index for :func:`interpolate_positions` /
        :func:`interpolate_rotations`.
    offset : float, seconds, added to ``t_est`` before matching (evo's ``offset_2``)

    Returns
    -------
    i_ref : ndarray of shape (k,), int (nearest) or float (fractional index, interpolation)
    i_est : ndarray of shape (k,), int, increasing
    """
    t_ref = _check_sorted(t_ref, "t_ref")
    t_est = _check_sorted(t_est, "t_est") + float(offset)
    if not (max_dt >= 0):
        raise ValueError(f"associate: max_dt must be >= 0, got {max_dt}")
    if not interpolate:
        if t_est.size > t_ref.size:                          # reference is the shorter one
            i_ref, i_est = _nearest_within(t_ref, t_est, max_dt)
        else:
            i_est, i_ref = _nearest_within(t_est, t_ref, max_dt)
        return i_ref, i_est
    if t_ref.size == 0:
        return np.zeros(0), np.zeros(0, int)
    k = np.searchsorted(t_ref, t_est, side="right") - 1      # t_ref[k] <= t_est < t_ref[k+1]
    exact = (k >= 0) & (t_ref[np.clip(k, 0, None)] == t_est)
    inside = (k >= 0) & (k < t_ref.size - 1)
    kc = np.clip(k, 0, max(t_ref.size - 2, 0))
    lo = t_ref[kc]
    hi = t_ref[np.minimum(kc + 1, t_ref.size - 1)]
    ok = exact | (inside & (t_est - lo <= max_dt) & (hi - t_est <= max_dt))
    i_est = np.flatnonzero(ok)
    span = np.where(hi > lo, hi - lo, 1.0)
    frac = np.where(exact, 0.0, (t_est - lo) / span)
    base = np.where(exact, np.clip(k, 0, None), kc)
    return (base + frac)[ok].astype(float), i_est


def _split_index(i_frac: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    i_frac = np.asarray(i_frac, dtype=float)
    i0 = np.clip(np.floor(i_frac).astype(int), 0, n - 1)
    i1 = np.minimum(i0 + 1, n - 1)
    s = np.clip(i_frac - i0, 0.0, 1.0)
    return i0, i1, s


def interpolate_positions(p: np.ndarray, i_frac: np.ndarray) -> np.ndarray:
    """Linear interpolation of positions ``p`` (n, 3) at fractional indices (k,) -> (k, 3)."""
    p = np.asarray(p, dtype=float)
    i0, i1, s = _split_index(i_frac, len(p))
    return p[i0] + s[:, None] * (p[i1] - p[i0])


def interpolate_rotations(R: np.ndarray, i_frac: np.ndarray) -> np.ndarray:
    """Slerp of rotations ``R`` (n, 3, 3) at fractional indices (k,) -> (k, 3, 3)."""
    R = np.asarray(R, dtype=float)
    i0, i1, s = _split_index(i_frac, len(R))
    return quat_to_matrix(slerp(matrix_to_quat(R[i0]), matrix_to_quat(R[i1]), s))   # only the rows needed


# --------------------------------------------------------------------------- basic errors
def position_errors(p_ref: np.ndarray, p_est: np.ndarray) -> np.ndarray:
    """Per-axis errors ``p_est - p_ref``, (n, 3) metres, in the reference's frame."""
    p_ref = np.asarray(p_ref, dtype=float)
    p_est = np.asarray(p_est, dtype=float)
    if p_ref.shape != p_est.shape:
        raise ValueError(f"position_errors: shapes differ, {p_ref.shape} vs {p_est.shape}")
    return p_est - p_ref


def _rows(err: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    err = np.asarray(err, dtype=float)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != err.shape[:1]:
            raise ValueError(f"mask: expected shape {err.shape[:1]}, got {mask.shape}")
        err = err[mask]
    return err


def mean_absolute_error(err: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Per-axis mean |error| (the thesis's Tables 6.2, 7.1), NaN rows ignored.

    Parameters
    ----------
    err : ndarray of shape (n, d) (or (n,))
    mask : ndarray of shape (n,), bool, optional: rows to use (e.g. frames with landmarks)

    Returns
    -------
    ndarray of shape (d,) (or a float for 1-D input); NaN where no row is left
    """
    e = _rows(err, mask)
    with np.errstate(invalid="ignore"):
        out = np.nanmean(np.abs(e), axis=0) if e.shape[0] else np.full(e.shape[1:], np.nan)
    return float(out) if np.ndim(out) == 0 else out


def rmse(err: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray | float:
    """Root mean square error: per column for (n, d) input, a float for (n,) input."""
    e = _rows(err, mask)
    with np.errstate(invalid="ignore"):
        out = np.sqrt(np.nanmean(e * e, axis=0)) if e.shape[0] else np.full(e.shape[1:], np.nan)
    return float(out) if np.ndim(out) == 0 else out


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle (radians, [0, pi]) of rotations (..., 3, 3), accurate also for tiny angles."""
    R = np.asarray(R, dtype=float)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    tr = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    return np.arctan2(np.linalg.norm(v, axis=-1), tr - 1.0)   # 2 sin(a), 2 cos(a)


def orientation_error_deg(R_ref: np.ndarray, R_est: np.ndarray) -> np.ndarray:
    """Angle of ``R_ref^T R_est`` in degrees, (n,) -- evo's APE ``rotation_angle_deg``."""
    R_ref = np.asarray(R_ref, dtype=float)
    R_est = np.asarray(R_est, dtype=float)
    return np.degrees(rotation_angle(np.swapaxes(R_ref, -1, -2) @ R_est))


def euler_errors_deg(R_ref: np.ndarray, R_est: np.ndarray) -> np.ndarray:
    """Per-axis Z-Y-X Euler differences ``est - ref`` in degrees, (n, 3) as (roll, pitch, yaw),
    each wrapped into [-180, 180) (thesis Tables 6.2, 7.1 list yaw, pitch, roll)."""
    e_ref = np.stack(matrix_to_euler_zyx(R_ref), axis=-1)
    e_est = np.stack(matrix_to_euler_zyx(R_est), axis=-1)
    return np.degrees(wrap_angle(e_est - e_ref))


# --------------------------------------------------------------------------- the headline
#: The figure every command, the API, the report and the demo lead with: what the flight
#: measures (between the landmarks the camera sees, the estimate only carries the telemetry).
HEADLINE_NAME = "3-D RMSE over the frames with landmarks in view"
#: The figure beside it, under its own name: every evaluated frame (climb and landing too).
ALL_FRAMES_NAME = "3-D RMSE over all frames"


def headline(errors: np.ndarray, with_landmarks: np.ndarray) -> dict[str, Any]:
    """The headline figures of per-frame 3-D position errors.

    Parameters
    ----------
    errors : ndarray of shape (n,), |p_est - p_ref| per evaluated frame, metres
    with_landmarks : ndarray of shape (n,), bool: a landmark was in view in that frame

    Returns
    -------
    dict with ``rmse_3d_with_landmarks`` (m, NaN when no frame saw a landmark),
    ``frames_with_landmarks``, ``rmse_3d_all_frames`` (m) and ``frames_all``, plus the two
    names (``name``, ``all_frames_name``).
    """
    e = np.asarray(errors, float).ravel()
    vis = np.asarray(with_landmarks, bool).ravel()
    rms = (lambda x: float(np.sqrt(np.mean(x ** 2))) if len(x) else float("nan"))
    return {"name": HEADLINE_NAME, "rmse_3d_with_landmarks": rms(e[vis]), "frames_with_landmarks": int(vis.sum()),
            "all_frames_name": ALL_FRAMES_NAME, "rmse_3d_all_frames": rms(e), "frames_all": int(len(e))}


def _mm(v) -> str:
    return "n/a" if v is None or not math.isfinite(float(v)) else f"{1000.0 * float(v):.2f} mm"


def format_headline(h: dict[str, Any]) -> str:
    """One line: the headline figure, its name and frame count, then the all-frames figure
    under its own name (``h`` from :func:`headline`)."""
    return (f"3-D RMSE over the {h['frames_with_landmarks']} frames with landmarks in view: "
            f"{_mm(h['rmse_3d_with_landmarks'])} (over all {h['frames_all']} frames: "
            f"{_mm(h['rmse_3d_all_frames'])})")


# --------------------------------------------------------------------------- APE
@dataclass(frozen=True)
class ApeResult:
    """Absolute trajectory error after an optional alignment.

    Attributes
    ----------
    errors : ndarray of shape (n,), |p_ref - p_est'| per pair, metres
    stats : ErrorStats of ``errors``
    alignment : Alignment applied to the estimate
    p_est_aligned : ndarray of shape (n, 3)
    R_est_aligned : ndarray of shape (n, 3, 3) or None
    rotation_errors_deg : ndarray of shape (n,) or None, angle of R_ref^T R_est'
    rotation_stats : ErrorStats or None
    """

    errors: np.ndarray
    stats: ErrorStats
    alignment: Alignment
    p_est_aligned: np.ndarray
    R_est_aligned: np.ndarray | None = None
    rotation_errors_deg: np.ndarray | None = None
    rotation_stats: ErrorStats | None = None

    @property
    def rmse(self) -> float:
        return self.stats.rmse


def ape(p_ref: np.ndarray, p_est: np.ndarray, R_ref: np.ndarray | None = None,
        R_est: np.ndarray | None = None, align: str = "none",
        mask: np.ndarray | None = None) -> ApeResult:
    """Absolute trajectory error (evo's APE, translation part) of associated pairs.

    Parameters
    ----------
    p_ref, p_est : ndarray of shape (n, 3), metres, associated pairs
    R_ref, R_est : ndarray of shape (n, 3, 3), optional: adds the rotation-angle error
    align : ``"none"``, ``"se3"``, ``"sim3"`` (Umeyama, evo's ``-a`` / ``-as``) or ``"yaw"``
        (rotation about z + translation); the transform is fitted on the pairs used
    mask : ndarray of shape (n,), bool, optional: pairs to use

    Returns
    -------
    ApeResult (arrays hold the masked pairs only)
    """
    p_ref = _rows(p_ref, mask)
    p_est = _rows(p_est, mask)
    if p_ref.shape != p_est.shape or p_ref.ndim != 2 or p_ref.shape[1] != 3:
        raise ValueError(f"ape: p_ref and p_est must be (n, 3) of one shape, got {p_ref.shape}, {p_est.shape}")
    if p_ref.shape[0] == 0:
        raise ValueError("ape: no associated pairs")
    A = _align(p_ref, p_est, align)
    R_est_m = None if R_est is None else _rows(R_est, mask)
    p_al, R_al = A.apply(p_est, R_est_m)
    errors = np.linalg.norm(p_ref - p_al, axis=1)
    rot_err = rot_stats = None
    if R_ref is not None and R_al is not None:
        rot_err = orientation_error_deg(_rows(R_ref, mask), R_al)
        rot_stats = error_stats(rot_err)
    return ApeResult(errors, error_stats(errors), A, p_al, R_al, rot_err, rot_stats)


# --------------------------------------------------------------------------- relative error
@dataclass(frozen=True)
class RelativeResult:
    """Relative pose error over pairs ``(i, j)`` (evo's RPE, TUM RGB-D notation).

    translation_errors : (k,) metres, ||trans(E_ij)||, E_ij = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)
    rotation_errors_deg : (k,) degrees, angle of E_ij
    """

    pairs: np.ndarray
    translation_errors: np.ndarray
    rotation_errors_deg: np.ndarray
    translation_stats: ErrorStats
    rotation_stats: ErrorStats


def _pairs(p: np.ndarray, t: np.ndarray | None, delta: float, unit: str, all_pairs: bool,
           rel_tol: float) -> np.ndarray:
    n = len(p)
    if unit == "frames":
        d = int(delta)
        if d != delta or d < 1:
            raise ValueError(f"relative_error: delta in frames must be a positive integer, got {delta}")
        if all_pairs:
            i = np.arange(max(n - d, 0))
            return np.stack([i, i + d], 1)
        ids = np.arange(0, n, d)
        return np.stack([ids[:-1], ids[1:]], 1)
    if delta <= 0:
        raise ValueError(f"relative_error: delta must be > 0, got {delta}")
    if unit == "m":
        steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
        along = np.concatenate([[0.0], np.cumsum(steps)])
    elif unit == "s":
        if t is None:
            raise ValueError("relative_error: unit 's' needs the times t")
        along = np.asarray(t, dtype=float) - float(t[0])
        steps = np.diff(along)
    else:
        raise ValueError(f"relative_error: unit must be 'frames', 'm' or 's', got {unit!r}")
    out = []
    if all_pairs:
        tol = delta * rel_tol
        for i in range(n - 1):
            rest = along[i + 1:] - along[i]
            j = int(np.argmin(np.abs(rest - delta)))
            if abs(rest[j] - delta) <= tol:
                out.append((i, i + 1 + j))
    else:
        ids, acc = [0], 0.0
        for i in range(1, n):                   # evo.core.filters.filter_pairs_by_path
            acc += float(steps[i - 1])
            if acc >= delta:
                ids.append(i)
                acc = 0.0
        out = list(zip(ids[:-1], ids[1:]))
    return np.asarray(out, dtype=int).reshape(-1, 2)


def relative_error(p_ref: np.ndarray, p_est: np.ndarray, delta: float, unit: str = "m",
                   R_ref: np.ndarray | None = None, R_est: np.ndarray | None = None,
                   t: np.ndarray | None = None, all_pairs: bool = False,
                   pairs_from: str = "est", rel_tol: float = 0.1) -> RelativeResult:
    """Relative error over a travelled distance (``unit="m"``), a time (``"s"``) or a number
    of frames (``"frames"``), for associated pairs.

    Pairs follow ``evo`` (consecutive pairs; ``all_pairs`` takes every start with an end
    within ``rel_tol * delta`` of ``delta``); by default they are chosen on the estimate's
    path (evo's default, ``pairs_from="est"``), or on the reference's (``"ref"``).
    Rotations default to identity, which makes the error the displacement difference.

    Parameters
    ----------
    p_ref, p_est : ndarray of shape (n, 3), metres
    delta : float, metres, seconds or frames
    R_ref, R_est : ndarray of shape (n, 3, 3), optional
    t : ndarray of shape (n,), seconds, needed for ``unit="s"``
    """
    p_ref = np.asarray(p_ref, dtype=float)
    p_est = np.asarray(p_est, dtype=float)
    n = len(p_ref)
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    R_ref = eye if R_ref is None else np.asarray(R_ref, dtype=float)
    R_est = eye if R_est is None else np.asarray(R_est, dtype=float)
    if pairs_from not in ("est", "ref"):
        raise ValueError(f"relative_error: pairs_from must be 'est' or 'ref', got {pairs_from!r}")
    pairs = _pairs(p_est if pairs_from == "est" else p_ref, t, delta, unit, all_pairs, rel_tol)
    i, j = pairs[:, 0], pairs[:, 1]
    RiT_ref = np.swapaxes(R_ref[i], -1, -2)
    RiT_est = np.swapaxes(R_est[i], -1, -2)
    dQ_R = RiT_ref @ R_ref[j]                                  # Q_i^-1 Q_j
    dQ_t = np.einsum("nij,nj->ni", RiT_ref, p_ref[j] - p_ref[i])
    dP_R = RiT_est @ R_est[j]                                  # P_i^-1 P_j
    dP_t = np.einsum("nij,nj->ni", RiT_est, p_est[j] - p_est[i])
    E_R = np.swapaxes(dQ_R, -1, -2) @ dP_R                     # dQ^-1 dP
    E_t = np.einsum("nji,nj->ni", dQ_R, dP_t - dQ_t)
    te = np.linalg.norm(E_t, axis=1)
    re = np.degrees(rotation_angle(E_R))
    return RelativeResult(pairs, te, re, error_stats(te), error_stats(re))


# --------------------------------------------------------------------------- consistency
def nees(err: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Normalised estimation error squared ``e^T P^-1 e`` per row.

    Parameters
    ----------
    err : ndarray of shape (n, d)
    cov : ndarray of shape (n, d, d), the estimator's covariance of the same quantity

    Returns
    -------
    ndarray of shape (n,): chi-square with d degrees of freedom for a consistent estimator;
    NaN where the error or covariance is not finite or the covariance is singular.
    """
    err = np.asarray(err, dtype=float)
    cov = np.asarray(cov, dtype=float)
    if err.ndim == 1:
        err = err[:, None]
        cov = cov.reshape(-1, 1, 1)
    if cov.shape != err.shape + err.shape[-1:]:
        raise ValueError(f"nees: cov must have shape {err.shape + err.shape[-1:]}, got {cov.shape}")
    out = np.full(err.shape[0], np.nan)
    ok = np.all(np.isfinite(err), axis=1) & np.all(np.isfinite(cov), axis=(1, 2))
    try:                                                     # all rows in one batched solve
        out[ok] = np.einsum("ni,ni->n", err[ok], np.linalg.solve(cov[ok], err[ok][..., None])[..., 0])
    except np.linalg.LinAlgError:                            # a singular covariance: row by row
        for k in np.flatnonzero(ok):
            try:
                out[k] = float(err[k] @ np.linalg.solve(cov[k], err[k]))
            except np.linalg.LinAlgError:
                pass
    return out


def share_inside_3sigma(err: np.ndarray, sigma: np.ndarray, k: float = 3.0,
                        mask: np.ndarray | None = None) -> np.ndarray:
    """Per-axis share of rows with ``|err| <= k sigma`` (0..1), rows with NaN ignored.

    ``err`` and ``sigma`` : ndarray of shape (n, d); returns (d,).  For a Gaussian consistent
    estimator about 0.9973 at k = 3.
    """
    e = _rows(err, mask)
    s = _rows(sigma, mask)
    if e.shape != s.shape:
        raise ValueError(f"share_inside_3sigma: err {e.shape} and sigma {s.shape} differ")
    valid = np.isfinite(e) & np.isfinite(s)
    inside = (np.abs(e) <= k * s) & valid
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sum(inside, axis=0) / np.sum(valid, axis=0)


def chi2_interval(dof: int, n_runs: int = 1, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided band for the NEES averaged over ``n_runs`` independent runs.

    The sum of ``n_runs`` chi-square(dof) values is chi-square(n_runs * dof); the band of the
    average is its quantiles divided by ``n_runs`` (Bar-Shalom et al., 2001, section 5.4).
    """
    a = 0.5 * (1.0 - confidence)
    k = dof * n_runs
    return chi2_ppf(a, k) / n_runs, chi2_ppf(1.0 - a, k) / n_runs


# --------------------------------------------------------------------------- trajectory vs reference
@dataclass(frozen=True)
class TrajectoryEvaluation:
    """A :class:`~fgloc.trajectory.Trajectory` compared with a reference.

    Rows are the associated frames (``i_est`` indexes the trajectory).  Position errors,
    sigmas and covariances are in the reference frame (after ``alignment``).
    """

    estimator: str
    t: np.ndarray                         # (k,) estimate times
    i_est: np.ndarray                     # (k,) rows of the trajectory
    p_ref: np.ndarray                     # (k, 3)
    p_est: np.ndarray                     # (k, 3), aligned
    err: np.ndarray                       # (k, 3) est - ref, metres
    sigma: np.ndarray                     # (k, 3) 1-sigma per axis, metres
    nees: np.ndarray                      # (k,) position NEES (3 dof)
    with_landmarks: np.ndarray            # (k,) bool
    ape: ApeResult
    euler_err_deg: np.ndarray | None      # (k, 3) roll, pitch, yaw
    orientation_err_deg: np.ndarray | None  # (k,)
    alignment: Alignment
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def headline(self) -> str:
        """The headline line (:func:`format_headline`): 3-D RMSE over the frames with
        landmarks in view, with their count, and beside it the all-frames figure."""
        return format_headline(self.summary["headline"])


def _vec(a) -> list[float] | None:
    return None if a is None else [float(x) for x in np.asarray(a).ravel()]


def evaluate_trajectory(trajectory, t_ref: np.ndarray, p_ref: np.ndarray, R_ref: np.ndarray | None = None,
                        max_dt: float = 0.01, interpolate: bool = True, align: str = "none",
                        offset: float = 0.0) -> TrajectoryEvaluation:
    """Compare a :class:`~fgloc.trajectory.Trajectory` with a reference trajectory.

    Parameters
    ----------
    trajectory : Trajectory
    t_ref : ndarray of shape (n,), seconds; p_ref : (n, 3) metres; R_ref : (n, 3, 3) or None
    max_dt, interpolate, offset : see :func:`associate` (the reference is interpolated at the
        estimate times by default: ground truth is usually denser than camera frames)
    align : see :func:`ape`; ``"none"`` when the reference is already in L

    Returns
    -------
    TrajectoryEvaluation, whose ``summary`` holds the figures of the thesis's Tables 6.2 and
    7.1 (per-axis mean absolute error over frames with landmarks, mean sigma), RMSE, APE,
    NEES and the share inside 3 sigma, as plain floats for JSON.

    Raises
    ------
    ValueError when no estimate time can be associated with the reference.
    """
    i_ref, i_est = associate(t_ref, trajectory.t, max_dt=max_dt, interpolate=interpolate, offset=offset)
    if len(i_est) == 0:
        raise ValueError(f"evaluate_trajectory: no estimate time of {trajectory.estimator!r} lies within "
                         f"{max_dt} s of the reference")
    return evaluate_associated(trajectory, i_ref, i_est, p_ref, R_ref, interpolate=interpolate, align=align)


def evaluate_associated(trajectory, i_ref: np.ndarray, i_est: np.ndarray, p_ref: np.ndarray,
                        R_ref: np.ndarray | None = None, interpolate: bool = True,
                        align: str = "none") -> TrajectoryEvaluation:
    """:func:`evaluate_trajectory` on pairs already found by :func:`associate` (``i_ref``
    fractional indices when ``interpolate``, else integer; ``i_est`` rows of the trajectory;
    at least one pair)."""
    if interpolate:
        p_r = interpolate_positions(p_ref, i_ref)
        R_r = None if R_ref is None else interpolate_rotations(R_ref, i_ref)
    else:
        p_r = np.asarray(p_ref, float)[i_ref]
        R_r = None if R_ref is None else np.asarray(R_ref, float)[i_ref]
    p_e = np.asarray(trajectory.p_L, float)[i_est]
    R_e = np.asarray(trajectory.R_L_B, float)[i_est]
    a = ape(p_r, p_e, R_r, R_e, align=align)
    A = a.alignment
    err = position_errors(p_r, a.p_est_aligned)
    cov = (A.s ** 2) * np.einsum("ij,njk,lk->nil", A.R, np.asarray(trajectory.position_cov, float)[i_est], A.R)
    sigma = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None))
    q = nees(err, cov)
    vis = np.asarray(trajectory.landmarks_in_view)[i_est] > 0
    eul = None if R_r is None else euler_errors_deg(R_r, a.R_est_aligned)
    ori = a.rotation_errors_deg
    mae_vis = mean_absolute_error(err, vis) if vis.any() else np.full(3, np.nan)
    summary: dict[str, Any] = {
        "estimator": trajectory.estimator,
        "pairs": int(len(i_est)),
        "pairs_with_landmarks": int(vis.sum()),
        "align": A.mode,
        "ape_rmse": a.stats.rmse,
        "ape_rmse_with_landmarks": error_stats(a.errors[vis]).rmse,
        "ape": a.stats.as_dict(),
        "mae_xyz": _vec(mean_absolute_error(err)),
        "mae_xyz_with_landmarks": _vec(mae_vis),
        "rmse_xyz": _vec(rmse(err)),
        "mean_sigma_xyz": _vec(np.nanmean(sigma, axis=0)),
        "mean_sigma_xyz_with_landmarks": _vec(np.nanmean(sigma[vis], axis=0) if vis.any() else np.full(3, np.nan)),
        "share_inside_3sigma_xyz": _vec(share_inside_3sigma(err, sigma)),
        "nees_mean": float(np.nanmean(q)) if np.isfinite(q).any() else float("nan"),
        "alignment": A.as_dict(),
        "headline": headline(a.errors, vis),
    }
    if eul is not None:
        summary["mae_rpy_deg"] = _vec(mean_absolute_error(eul))
        summary["mae_rpy_deg_with_landmarks"] = _vec(mean_absolute_error(eul, vis) if vis.any() else np.full(3, np.nan))
        summary["orientation_error_deg"] = a.rotation_stats.as_dict()
    return TrajectoryEvaluation(trajectory.estimator, np.asarray(trajectory.t, float)[i_est], i_est, p_r,
                                a.p_est_aligned, err, sigma, q, vis, a, eul, ori, A, summary)
