"""Time alignment: telemetry at camera-frame times, velocity integrals between frames.

Velocity is interpolated linearly and attitude by quaternion slerp (of R_NED_FRD); a
constant camera - telemetry offset ``time_offset`` (seconds) means a frame stamped ``t`` on the
camera clock was taken at telemetry time ``t + time_offset``.  Only numpy here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.errors import FglocError
from fgloc.frames import euler_zyx_to_matrix, matrix_to_euler_zyx, matrix_to_quat, quat_to_matrix, slerp


@dataclass(frozen=True)
class TelemetrySample:
    """Telemetry at query times: ``v_ned`` (n, 3), ``rpy`` (n, 3) and ``gap`` (n,) — the length
    of the telemetry interval (s) the time falls in, for gap checks."""

    t: np.ndarray
    v_ned: np.ndarray
    rpy: np.ndarray
    gap: np.ndarray


def _bracket(t_tel, t, source):
    t = np.atleast_1d(np.asarray(t, dtype=float))
    lo, hi = t_tel[0], t_tel[-1]
    bad = (t < lo - 1e-9) | (t > hi + 1e-9)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise FglocError(
            f"{source}: time {t[i]:.3f} s lies outside the telemetry span [{lo:.3f}, {hi:.3f}] s")
    j = np.clip(np.searchsorted(t_tel, t, side="right") - 1, 0, len(t_tel) - 2)
    dt = t_tel[j + 1] - t_tel[j]
    s = np.clip((t - t_tel[j]) / dt, 0.0, 1.0)
    return t, j, s, dt


def telemetry_at(telemetry, t, time_offset: float = 0.0) -> TelemetrySample:
    """Interpolate ``telemetry`` (a :class:`fgloc.flight.Telemetry`) at camera times ``t``.

    Velocity: linear.  Attitude: slerp between the bracketing R_NED_FRD.  A time outside the
    telemetry span raises :class:`FglocError` naming the source and the time.
    """
    t_tel = np.asarray(telemetry.t, float)
    if len(t_tel) < 2:
        raise FglocError(f"{telemetry.source}: need at least 2 telemetry rows, got {len(t_tel)}")
    tq, j, s, dt = _bracket(t_tel, np.asarray(t, float) + time_offset, telemetry.source)
    v = telemetry.v_ned[j] * (1.0 - s)[:, None] + telemetry.v_ned[j + 1] * s[:, None]
    q = matrix_to_quat(euler_zyx_to_matrix(telemetry.rpy[:, 0], telemetry.rpy[:, 1], telemetry.rpy[:, 2]))
    qi = slerp(q[j], q[j + 1], s)
    roll, pitch, yaw = matrix_to_euler_zyx(quat_to_matrix(qi))
    return TelemetrySample(t=tq - time_offset, v_ned=v, rpy=np.stack([roll, pitch, yaw], -1), gap=dt)


def integrate_velocity(telemetry, t0: float, t1: float, time_offset: float = 0.0) -> np.ndarray:
    """Exact integral (3,) of the piecewise-linear telemetry NED velocity over [t0, t1]
    (camera times), metres — the displacement of eq. 4.13 for irregular frame spacing."""
    t_tel = np.asarray(telemetry.t, float)
    a, b = t0 + time_offset, t1 + time_offset
    if b < a:
        raise ValueError("integrate_velocity: t1 < t0")
    _bracket(t_tel, [a, b], telemetry.source)
    inner = t_tel[(t_tel > a) & (t_tel < b)]
    knots = np.concatenate([[a], inner, [b]])
    vk = np.stack([np.interp(knots, t_tel, telemetry.v_ned[:, i]) for i in range(3)], -1)
    return np.sum(0.5 * (vk[1:] + vk[:-1]) * np.diff(knots)[:, None], axis=0)


def telemetry_gaps(telemetry, max_gap: float) -> list[tuple[float, float]]:
    """Intervals (t_start, t_end) where consecutive telemetry rows are more than ``max_gap`` s apart."""
    t = np.asarray(telemetry.t, float)
    i = np.flatnonzero(np.diff(t) > max_gap)
    return [(float(t[k]), float(t[k + 1])) for k in i]


def flag_gaps(telemetry, t, max_gap: float, time_offset: float = 0.0) -> np.ndarray:
    """Which camera times ``t`` (n,) have no telemetry within ``max_gap`` seconds: (n,) bool.

    True where ``t + time_offset`` falls strictly inside an interval between consecutive
    telemetry rows longer than ``max_gap`` (there :func:`telemetry_at` bridges the gap by
    interpolation instead of measuring), or outside the telemetry span altogether.  A time
    on a telemetry row is never flagged.
    """
    t_tel = np.asarray(telemetry.t, float)
    tq = np.atleast_1d(np.asarray(t, float)) + time_offset
    if len(t_tel) < 2:
        return ~np.isclose(tq, t_tel[0], rtol=0.0, atol=1e-9) if len(t_tel) else np.ones(len(tq), bool)
    outside = (tq < t_tel[0] - 1e-9) | (tq > t_tel[-1] + 1e-9)
    j = np.clip(np.searchsorted(t_tel, tq, side="right") - 1, 0, len(t_tel) - 2)
    on_row = np.isclose(tq, t_tel[j], rtol=0.0, atol=1e-9) | np.isclose(tq, t_tel[j + 1], rtol=0.0, atol=1e-9)
    return outside | (~on_row & (t_tel[j + 1] - t_tel[j] > max_gap))
