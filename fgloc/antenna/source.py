"""The source's pose at the receiver's sample times, in the AUT frame, with its 1 sigma
(spec section 6): from the smoother's solution at the camera frames and the telemetry between.

Between two frames k, k+1 (camera times t_k < s <= t_k+1, w = (s - t_k) / (t_k+1 - t_k))
the pose follows the model the smoother uses between them:

- position: the telemetry velocity integrated from each bracketing frame, pulled to meet the
  other (the mean of a Brownian bridge pinned at both frames):
  ``p(s) = p_k + D(t_k, s) + w (p_k+1 - p_k - D(t_k, t_k+1))``, D the integral of the
  telemetry velocity in L (eq. 4.13 over [t_k, s], the solved time offset and O_LA); the
  bridge's own noise has variance ``sigma_k^2 w (1 - w)`` per L axis, sigma_k the
  velocity-between factor's sigma over the interval;
- attitude: the telemetry's, corrected by each frame's correction ``C_k = R_tel(t_k)^T R_k``
  interpolated on SO(3): ``R(s) = R_tel(s) C_k Exp(w Log(C_k^T C_k+1))``;
- the source and its dipole through the camera's pose and the nominal mounting
  (:func:`fgloc.antenna.geometry.source_in_L`), then the AUT frame and (r, theta, phi, psi).

The covariance: the joint marginal of the two bracketing poses and the misalignment
(:class:`~fgloc.trajectory.PosePairs`), the bridge's noise, the lever arm's, the AUT survey's
and the mounting's (camera.yaml ``mounting_sigma``), pushed through the analytic Jacobians.
Everything is vectorised over the samples.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.align import TelemetryTrack
from fgloc.antenna import geometry as G
from fgloc.antenna.files import SOURCE_COLUMNS
from fgloc.errors import FglocError
from fgloc.frames import (R_L_ENU, R_L_NED, autopilot_A, matrix_to_quat, quat_to_matrix, slerp, so3_exp, so3_log,
                          so3_right_jacobian, so3_right_jacobian_inv)

#: samples per chunk of the covariance propagation (bounds the memory of the (n, d, d) blocks)
CHUNK = 20000
#: s, half-width of the moving average of the telemetry's velocity and attitude between frames
#: (as the smoother's ``rate_window``): averaging takes out the samples' white noise, and what
#: it changes of the motion (a constant or linear offset over an interval, from the
#: acceleration) is what the bridge's pull to both frames removes
VELOCITY_WINDOW = 0.5
#: nodes of the composite Simpson rule of the attitude's moving average (odd)
_AVERAGE_NODES = 17
#: grid points per telemetry interval on which the averaged attitude is computed
ATTITUDE_GRID = 4
#: s: a sample this close outside the first or last frame counts as at it (clock rounding)
TIME_TOL = 1e-9


@dataclass(frozen=True)
class SourcePoses:
    """The source at the samples: ``t`` (n,) camera clock; ``values`` name -> (n,) for the
    columns of source.csv (x .. psi and their sigma_*); ``in_view`` (n,) bool; ``cov`` (n, 7, 7)
    of (x, y, z, r, theta, phi, psi); ``s_L``, ``axis_L`` (n, 3) the phase centre and the
    dipole axis in L."""

    t: np.ndarray
    values: dict
    in_view: np.ndarray
    cov: np.ndarray
    s_L: np.ndarray
    axis_L: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


def bracket(t_frames, ts, where: str = "samples.csv", lines=None):
    """(k, w): the frame interval [t_k, t_k+1] of each sample time and the fraction through it.
    A sample outside [t_0, t_n-1] is a :class:`FglocError` naming the first one (its file line
    when ``lines`` is given) and how many there are."""
    t_frames = np.asarray(t_frames, float)
    ts = np.asarray(ts, float)
    if len(t_frames) < 2:
        raise FglocError(f"{where}: the solution has {len(t_frames)} frame(s); a source pose needs two")
    out = (ts < t_frames[0] - TIME_TOL) | (ts > t_frames[-1] + TIME_TOL)
    if np.any(out):
        i = int(np.flatnonzero(out)[0])
        at = f"line {lines[i]}" if lines is not None else f"sample {i}"
        raise FglocError(f"{where}: {at}: t = {float(ts[i])!r} s is outside the flight's frames "
                         f"[{float(t_frames[0])!r}, {float(t_frames[-1])!r}] s (camera clock); "
                         f"{int(out.sum())} sample(s) outside")
    k = np.clip(np.searchsorted(t_frames, ts, side="right") - 1, 0, len(t_frames) - 2)
    w = np.clip((ts - t_frames[k]) / (t_frames[k + 1] - t_frames[k]), 0.0, 1.0)
    return k, w


def interpolate_rotation(C_a, C_b, w):
    """``C(w) = C_a Exp(w Log(C_a^T C_b))`` (n, 3, 3) and the Jacobians (n, 3, 3) of its right
    perturbation by the right perturbations of C_a and C_b:
    ``Exp(-w D) - w Jr(w D) Jl^-1(D)`` and ``w Jr(w D) Jr^-1(D)``, D = Log(C_a^T C_b)."""
    D = so3_log(np.swapaxes(C_a, -1, -2) @ C_b)
    wD = w[:, None] * D
    C = C_a @ so3_exp(wD)
    Jr_w = so3_right_jacobian(wD)
    J_b = w[:, None, None] * Jr_w @ so3_right_jacobian_inv(D)
    J_a = so3_exp(-wD) - w[:, None, None] * Jr_w @ so3_right_jacobian_inv(-D)     # Jl^-1(D) = Jr^-1(-D)
    return C, J_a, J_b


def bridge_positions(p_a, p_b, D_as, D_ab, w):
    """``p(s) = p_a + D(a, s) + w (p_b - p_a - D(a, b))`` (n, 3): the telemetry's displacement
    from each frame, pulled to meet the other."""
    return p_a + D_as + w[:, None] * (p_b - p_a - D_ab)


def averaged_antiderivative(track: TelemetryTrack, tq, window: float) -> np.ndarray:
    """The antiderivative (n, 3) of the telemetry NED velocity averaged over ``tq +- window``:
    ``(G(t + W) - G(t - W)) / 2W`` with G the exact integral of the piecewise-quadratic
    antiderivative of the interpolated velocity; ``window`` 0: the velocity itself."""
    tq = np.asarray(tq, float)
    if window <= 0:
        return track.antiderivative(tq)
    return (_double_antiderivative(track, tq + window) - _double_antiderivative(track, tq - window)) / (2 * window)


def _double_antiderivative(track: TelemetryTrack, tq) -> np.ndarray:
    """G(t) (n, 3): the integral of the velocity's antiderivative from the first sample (times
    outside the span continue the end segments' polynomials)."""
    t, v, F = track.t, track.v, track._F
    h = np.diff(t)[:, None]
    dv = (v[1:] - v[:-1]) / h
    seg = F[:-1] * h + v[:-1] * h**2 / 2 + dv * h**3 / 6
    G0 = np.concatenate([np.zeros((1, 3)), np.cumsum(seg, axis=0)])
    j = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 2)
    d = (tq - t[j])[:, None]
    return G0[j] + F[j] * d + v[j] * d**2 / 2 + dv[j] * d**3 / 6


def _simpson(window: float):
    x = np.linspace(-window, window, _AVERAGE_NODES)
    w = np.ones(_AVERAGE_NODES)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return x, w / w.sum()


def averaged_attitude(track: TelemetryTrack, tq, window: float) -> np.ndarray:
    """R_NED_FRD (n, 3, 3) averaged over ``tq +- window``: ``R(t) Exp(mean_j Log(R(t)^T R(t + x_j)))``
    (the rotation-vector mean about the attitude at t, composite Simpson); ``window`` 0: the
    slerped attitude."""
    tq = np.asarray(tq, float)
    R0 = track.attitude(tq)[0]
    if window <= 0:
        return R0
    x, w = _simpson(window)
    Rx = track.attitude((tq[:, None] + x[None, :]).ravel())[0].reshape(len(tq), len(x), 3, 3)
    phi = so3_log(np.swapaxes(R0, -1, -2)[:, None] @ Rx)
    return R0 @ so3_exp(np.einsum("j,njk->nk", w, phi))


class AveragedAttitude:
    """:func:`averaged_attitude` on a grid of :data:`ATTITUDE_GRID` points per telemetry
    interval, slerped between (the average is smooth over the window: the grid's slerp error
    is the average's angular acceleration times (dt / grid)^2 / 8), exact at ``exact`` times."""

    def __init__(self, track: TelemetryTrack, window: float, span):
        self.track, self.window = track, window
        dt = float(np.median(np.diff(track.t))) / ATTITUDE_GRID
        lo, hi = span
        self.tg = np.arange(lo - dt, hi + 2 * dt, dt)
        self.q = matrix_to_quat(averaged_attitude(track, self.tg, window))

    def __call__(self, tq) -> np.ndarray:
        tq = np.asarray(tq, float)
        if self.window <= 0:
            return self.track.attitude(tq)[0]
        j = np.clip(np.searchsorted(self.tg, tq, side="right") - 1, 0, len(self.tg) - 2)
        s = (tq - self.tg[j]) / (self.tg[j + 1] - self.tg[j])
        return quat_to_matrix(slerp(self.q[j], self.q[j + 1], s))


def source_poses(trajectory, telemetry, camera, antenna, ts, lines=None, where: str = "samples.csv",
                 time_offset: float | None = None, velocity_latency: float | None = None,
                 attitude_sigma=None, window: float = VELOCITY_WINDOW) -> SourcePoses:
    """The source's pose at the sample times ``ts`` (camera clock) from a smoother solution
    (``trajectory`` with ``pose_pairs``; its ``info["calibration"]`` gives the time offset and
    velocity latency unless passed), the flight's telemetry and camera, and the antenna
    (:class:`~fgloc.antenna.files.Antenna`).  ``attitude_sigma`` (3,) rad: the telemetry
    attitude's noise (the smoother's ``motion.attitude_sigma``, default the bundled config's);
    ``window``: :data:`VELOCITY_WINDOW`.  See the module doc."""
    pairs = trajectory.pose_pairs
    if pairs is None:
        raise FglocError("source: the solution has no pose-pair covariances (run the batch smoother with "
                         "pose_pairs=True)")
    cal = dict(trajectory.info.get("calibration") or {})
    offset = float(cal.get("time_offset", 0.0) if time_offset is None else time_offset)
    latency = float(cal.get("velocity_latency", 0.0) if velocity_latency is None else velocity_latency)
    ts = np.asarray(ts, float)
    tf = np.asarray(trajectory.t, float)
    k, w = bracket(tf, ts, where, lines)
    track = TelemetryTrack(telemetry)
    o_la = float(trajectory.o_la)
    R_ln = R_L_NED(o_la)
    Rz_T = R_L_ENU(o_la)                             # Rz(O_LA)^T

    averaged = AveragedAttitude(track, window, (tf[0] + offset, tf[-1] + offset))

    def R_tel(tq):                                   # the autopilot's R_L_B (spec section 1), averaged
        return Rz_T @ autopilot_A(averaged(tq + offset))

    if attitude_sigma is None:
        from fgloc.graph.config import load_smoother_config
        attitude_sigma = load_smoother_config().motion.attitude_sigma
    att_var = float(np.max(np.asarray(attitude_sigma, float))) ** 2
    dt_tel = float(np.median(np.diff(track.t)))

    p_f, R_f = np.asarray(trajectory.p_L, float), np.asarray(trajectory.R_L_B, float)
    C_f = np.swapaxes(R_tel(tf), -1, -2) @ R_f       # each frame's correction (n_frames, 3, 3)
    F_f = averaged_antiderivative(track, tf + offset + latency, window) @ R_ln.T
    M = so3_exp(np.asarray(pairs.misalignment, float))
    n = len(ts)
    cols = {c: np.empty(n) for c in SOURCE_COLUMNS[1:-1]}
    cov_out = np.empty((n, 7, 7))
    s_all, a_all = np.empty((n, 3)), np.empty((n, 3))
    mount = float(camera.mounting_sigma or 0.0)
    for lo in range(0, n, CHUNK):
        sl = slice(lo, min(n, lo + CHUNK))
        kk, ww, tt = k[sl], w[sl], ts[sl]
        F_s = averaged_antiderivative(track, tt + offset + latency, window) @ R_ln.T
        p_s = bridge_positions(p_f[kk], p_f[kk + 1], F_s - F_f[kk], F_f[kk + 1] - F_f[kk], ww)
        C_s, J_a, J_b = interpolate_rotation(C_f[kk], C_f[kk + 1], ww)
        R_s = R_tel(tt) @ C_s
        s_L, a_L, J = G.source_in_L(p_s, R_s, M, camera.R_body_camera, camera.t_body_camera,
                                    antenna.lever_arm, antenna.axis)
        m = len(tt)
        d_pair = pairs.cov.shape[-1]
        H = np.zeros((m, 6, d_pair))                 # (s, a) by [X_k, X_k+1(, M)]
        H[:, 0:3, 0:3] = J["s_rot"] @ J_a
        H[:, 0:3, 3:6] = (1.0 - ww)[:, None, None] * R_f[kk]
        H[:, 0:3, 6:9] = J["s_rot"] @ J_b
        H[:, 0:3, 9:12] = ww[:, None, None] * R_f[kk + 1]
        H[:, 3:6, 0:3] = J["a_rot"] @ J_a
        H[:, 3:6, 6:9] = J["a_rot"] @ J_b
        if pairs.with_misalignment:
            H[:, 0:3, 12:15] = J["s_m"]
            H[:, 3:6, 12:15] = J["a_m"]
        P = H @ pairs.cov[kk] @ np.swapaxes(H, -1, -2)                # (m, 6, 6) in L
        # the bridge's own noise: what the telemetry's noise leaves between the frames it is
        # pulled to, w (1 - w) of the interval's variance, the share rho of it the average
        # over 2 window s leaves in an interval of h s (its increments over h, h < 2 window)
        h = tf[kk + 1] - tf[kk]
        rho = np.minimum(1.0, h / (2.0 * window)) if window > 0 else np.ones_like(h)
        bw = ww * (1.0 - ww) * rho
        P[:, 0:3, 0:3] += (pairs.interval_sigma[kk] ** 2 * bw[:, None])[:, :, None] * np.eye(3)
        # the attitude's: the telemetry's noise at s against the corrections at the frames
        # (4 w (1 - w) of twice a sample's variance, averaged over the window's samples)
        a_var = att_var * 8.0 * bw * (min(1.0, dt_tel / (2.0 * window)) if window > 0 else 1.0)
        Ja = np.concatenate([J["s_rot"], J["a_rot"]], axis=1)         # (m, 6, 3)
        P += a_var[:, None, None] * Ja @ np.swapaxes(Ja, -1, -2)
        if antenna.lever_arm_sigma:
            Jl = J["s_lever"]
            P[:, 0:3, 0:3] += antenna.lever_arm_sigma ** 2 * Jl @ np.swapaxes(Jl, -1, -2)
        if mount:
            Jm = np.concatenate([J["s_m"], J["a_m"]], axis=1)          # (m, 6, 3), sign irrelevant
            P += mount ** 2 * Jm @ np.swapaxes(Jm, -1, -2)
        d, a_A, RT = G.to_aut(s_L, a_L, antenna.aut_origin, antenna.aut_yaw)
        T = np.zeros((6, 6))
        T[:3, :3] = T[3:, 3:] = RT
        P = T @ P @ T.T
        if antenna.aut_origin_sigma:
            P[:, 0:3, 0:3] += antenna.aut_origin_sigma ** 2 * np.eye(3)   # R^T (s^2 I) R
        y, Jy = G.antenna_coordinates(d, a_A)
        Q = Jy @ P @ np.swapaxes(Jy, -1, -2)
        cov_out[sl] = Q
        sig = np.sqrt(np.clip(np.diagonal(Q, axis1=1, axis2=2), 0.0, None))
        rho = np.hypot(d[:, 0], d[:, 1])
        sig[:, 5] = np.where(rho < G.ZENITH_RHO, np.inf, sig[:, 5])
        for j, name in enumerate(("x", "y", "z", "r", "theta", "phi", "psi")):
            cols[name][sl] = y[:, j]
            cols["sigma_" + name][sl] = sig[:, j]
        s_all[sl], a_all[sl] = s_L, a_L
    seen = np.asarray(trajectory.landmarks_in_view) > 0
    in_view = seen[k] & seen[k + 1]
    return SourcePoses(t=ts, values=cols, in_view=in_view, cov=cov_out, s_L=s_all, axis_L=a_all)
