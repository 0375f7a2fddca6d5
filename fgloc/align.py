"""Time alignment: telemetry at camera-frame times, velocity integrals between frames.

Velocity is interpolated linearly and attitude by quaternion slerp (of R_NED_FRD); a
constant camera - telemetry offset ``time_offset`` (seconds) means a frame stamped ``t`` on the
camera clock was taken at telemetry time ``t + time_offset``.  Only numpy here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.errors import FglocError
from fgloc.frames import euler_zyx_to_matrix, matrix_to_euler_zyx, matrix_to_quat, quat_to_matrix, slerp, so3_log


@dataclass(frozen=True)
class TelemetrySample:
    """Telemetry at query times: ``v_ned`` (n, 3), ``rpy`` (n, 3) and ``gap`` (n,) — the length
    of the telemetry interval (s) the time falls in, for gap checks."""

    t: np.ndarray
    v_ned: np.ndarray
    rpy: np.ndarray
    gap: np.ndarray


def _check_span(t_tel, t, source):
    """Raise FglocError naming ``source`` when a time of ``t`` (n,) is outside ``t_tel``'s span."""
    lo, hi = t_tel[0], t_tel[-1]
    bad = (t < lo - 1e-9) | (t > hi + 1e-9)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise FglocError(
            f"{source}: time {t[i]:.3f} s lies outside the telemetry span [{lo:.3f}, {hi:.3f}] s")


def _bracket(t_tel, t, source):
    t = np.atleast_1d(np.asarray(t, dtype=float))
    _check_span(t_tel, t, source)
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
    # only the bracketing rows become quaternions: min(n_telemetry, 2 n_query) conversions
    # (the conversion is row-wise, so the values are those of converting every row)
    rows, inv = np.unique(np.concatenate([j, j + 1]), return_inverse=True)
    rpy = np.asarray(telemetry.rpy, float)[rows]
    q = matrix_to_quat(euler_zyx_to_matrix(rpy[:, 0], rpy[:, 1], rpy[:, 2]))
    qi = slerp(q[inv[:len(j)]], q[inv[len(j):]], s)
    roll, pitch, yaw = matrix_to_euler_zyx(quat_to_matrix(qi))
    return TelemetrySample(t=tq - time_offset, v_ned=v, rpy=np.stack([roll, pitch, yaw], -1), gap=dt)


def integrate_velocity(telemetry, t0: float, t1: float, time_offset: float = 0.0) -> np.ndarray:
    """Exact integral (3,) of the piecewise-linear telemetry NED velocity over [t0, t1]
    (camera times), metres — the displacement of eq. 4.13 for irregular frame spacing."""
    t_tel = np.asarray(telemetry.t, float)
    a, b = t0 + time_offset, t1 + time_offset
    if b < a:
        raise ValueError("integrate_velocity: t1 < t0")
    _check_span(t_tel, np.array([a, b]), telemetry.source)
    lo, hi = np.searchsorted(t_tel, a, side="right"), np.searchsorted(t_tel, b, side="left")
    knots = np.concatenate([[a], t_tel[lo:hi], [b]])           # a, the rows strictly inside, b
    w = slice(max(lo - 1, 0), hi + 1)                          # the rows bracketing [a, b]
    vk = np.stack([np.interp(knots, t_tel[w], telemetry.v_ned[w, i]) for i in range(3)], -1)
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
    gap = bracket_gap(t_tel, tq)                       # 0 on a row, never flagged
    return outside | ((gap > 0) & (gap > max_gap))


def bracket_gap(t_src, t_query) -> np.ndarray:
    """Length (s) of the source interval each query time falls in; 0 on a source sample
    (to 1e-9 s).

    Parameters
    ----------
    t_src : (n,) strictly increasing seconds, n >= 2
    t_query : (m,) seconds inside [t_src[0], t_src[-1]] (outside, the first / last interval)
    """
    t_src = np.asarray(t_src, float)
    tq = np.asarray(t_query, float)
    j = np.clip(np.searchsorted(t_src, tq, side="right") - 1, 0, len(t_src) - 2)
    dt = t_src[j + 1] - t_src[j]
    on_sample = np.isclose(tq, t_src[j], rtol=0.0, atol=1e-9) | np.isclose(tq, t_src[j + 1], rtol=0.0, atol=1e-9)
    return np.where(on_sample, 0.0, dt)


class TelemetryTrack:
    """Telemetry as functions of telemetry time, vectorised over query times.

    Velocity is the piecewise-linear interpolant of the samples (so its integral is exact,
    :meth:`displacement`); attitude is the slerp of R_NED_FRD between samples; the body rate
    is the telemetry's own ``p, q, r`` (interpolated linearly) when it has them, else the
    constant rate of each slerp interval.  Times outside the span are clamped to it (callers
    check the span where it matters).
    """

    def __init__(self, telemetry):
        self.source = telemetry.source
        self.t = np.asarray(telemetry.t, float)
        if len(self.t) < 2:
            raise FglocError(f"{telemetry.source}: need at least 2 telemetry rows, got {len(self.t)}")
        self.v = np.asarray(telemetry.v_ned, float)
        rpy = np.asarray(telemetry.rpy, float)
        self.q = matrix_to_quat(euler_zyx_to_matrix(rpy[:, 0], rpy[:, 1], rpy[:, 2]))
        h = np.diff(self.t)
        self._F = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * h[:, None] * (self.v[1:] + self.v[:-1]), 0)])
        R = quat_to_matrix(self.q)
        rel = np.einsum("nji,njk->nik", R[:-1], R[1:])                   # R_j^T R_{j+1}
        self._omega_frd_interval = so3_log(rel) / h[:, None]
        self.rates_frd = None if telemetry.rates_frd is None else np.asarray(telemetry.rates_frd, float)

    def _bracket(self, tq):
        tq = np.clip(np.atleast_1d(np.asarray(tq, float)), self.t[0], self.t[-1])
        j = np.clip(np.searchsorted(self.t, tq, side="right") - 1, 0, len(self.t) - 2)
        s = (tq - self.t[j]) / (self.t[j + 1] - self.t[j])
        return tq, j, s

    def velocity(self, tq) -> np.ndarray:
        """NED velocity (n, 3) at telemetry times ``tq`` (n,)."""
        _, j, s = self._bracket(tq)
        return self.v[j] * (1.0 - s)[:, None] + self.v[j + 1] * s[:, None]

    def antiderivative(self, tq) -> np.ndarray:
        """Integral (n, 3) of the NED velocity from the first sample to ``tq``, metres."""
        tq, j, s = self._bracket(tq)
        d = (tq - self.t[j])[:, None]
        h = (self.t[j + 1] - self.t[j])[:, None]
        return self._F[j] + self.v[j] * d + 0.5 * (self.v[j + 1] - self.v[j]) / h * d * d

    def displacement(self, a, b) -> tuple[np.ndarray, np.ndarray]:
        """(integral of v_NED over [a_i, b_i] (n, 3), its derivative by a common shift of both
        ends, ``v(b) - v(a)`` (n, 3)) — eq. 4.13 over irregular intervals."""
        return self.antiderivative(b) - self.antiderivative(a), self.velocity(b) - self.velocity(a)

    def attitude(self, tq) -> tuple[np.ndarray, np.ndarray]:
        """(R_NED_FRD (n, 3, 3), FRD body rate (n, 3) rad/s) at telemetry times ``tq``."""
        _, j, s = self._bracket(tq)
        R = quat_to_matrix(slerp(self.q[j], self.q[j + 1], s))
        if self.rates_frd is not None:
            w = self.rates_frd[j] * (1.0 - s)[:, None] + self.rates_frd[j + 1] * s[:, None]
        else:
            w = self._omega_frd_interval[j]
        return R, w

    def smoothed_velocity(self, tq, window: float) -> np.ndarray:
        """Mean NED velocity (n, 3) over ``tq +- window`` s (the exact mean of the interpolant)."""
        tq = np.atleast_1d(np.asarray(tq, float))
        return (self.antiderivative(tq + window) - self.antiderivative(tq - window)) / (2.0 * window)

    def smoothed_rate(self, tq, window: float) -> np.ndarray:
        """FRD body rate (n, 3) over ``tq +- window`` s: the telemetry's own ``p, q, r``
        averaged over the window when it has them, else ``Log(R(t - w)^T R(t + w)) / 2w`` of
        the slerped attitude."""
        tq = np.atleast_1d(np.asarray(tq, float))
        if self.rates_frd is not None:
            grid = tq[:, None] + np.linspace(-window, window, 9)[None, :]
            return self.attitude(grid.ravel())[1].reshape(len(tq), 9, 3).mean(axis=1)
        R0, _ = self.attitude(tq - window)
        R1, _ = self.attitude(tq + window)
        return so3_log(np.einsum("nji,njk->nik", R0, R1)) / (2.0 * window)
