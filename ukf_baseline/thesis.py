"""The thesis's localisation UKF (chapter 6, Table 6.1 and section 6.3) on a flight folder.

State ``x = [X, Y, Z, yaw, pitch, roll, o_la]`` as in :mod:`fgloc.models` (attitude = Z-Y-X
Euler angles of R_L_B).  Per camera frame k:

1. prediction with the motion model g (eq. 4.13-4.15) from frame k-1 to k, additive Qp
   (eq. 4.17-4.20) for that step's length;
2. one sequential measurement update per visible landmark (section 6.3: "one for each
   visible landmark"), measurement model h (eq. 4.22-4.27, the quadrant-correct azimuth of
   :func:`fgloc.models.cartesian_to_rae`), additive Rm with ``sigma_R^2 = C R^4`` at the
   *measured* range (eq. 4.33, "the range specific to that measurement");
3. no landmark: prediction only, the covariance grows (Fig. 6.6).

Start (section 6.3): the filter starts at the first frame with >= ``min_landmarks_to_start``
known landmarks.  The initial pose follows eq. 6.38 and Fig. 6.7, generalised:

- O_LA: the thesis draws the line through two even-numbered landmarks (which lie on the Y_L
  axis), reads its inclination in the image, levels it with pitch and roll and combines it
  with the compass heading.  Here every measured landmark vector ``v_B`` is rotated into ENU
  with the autopilot's full attitude (roll, pitch and the yaw that g itself uses, so that any
  compass bias is absorbed consistently into O_LA), and the rotation about Up that best maps
  the known landmark layout (centred) onto these vectors (centred) is the 2-D Procrustes
  angle ``atan2(sum a x b, sum a . b)``.  For two landmarks on the Y_L axis this is exactly
  the thesis's line inclination; for any layout it is its least-squares generalisation.
- position: eq. 6.38 ``p_body = p_landmark - R_L_B v_B`` averaged over the landmarks.
- covariance: the autopilot attitude noise and the start frame's measurement noise
  propagated through that computation (numerical Jacobian), inflated
  (:class:`~ukf_baseline.config.InitialCovariance`); a zero-length prediction maps the
  autopilot attitude into L (so attitude is correlated with O_LA as g makes it) and then the
  start frame's measurements update it, as at every other frame.

Frames before the start: the spec wants one row per camera frame, NaN-free.  The filter is
run backwards in time from the start frame's posterior (the same UKF with the motion model
reversed: position minus the telemetry displacement, attitude from the telemetry at the
earlier frame, Qp of the step's length) with the measurement updates of those frames, so
every frame gets an estimate and an honest, growing covariance; no measurement is used
twice.  ``info["frames_before_start"]`` says how many rows come from that backward pass.

Thesis defects (:class:`~ukf_baseline.config.ThesisDefects`, all off by default): the azimuth
of eq. 4.26 taken literally, sigma points reused in the first update of each frame, the
autopilot attitude taken frames late; with ``velocity: frame`` (eq. 4.13 literally) they let
``configs/thesis_as_implemented.yaml`` reproduce Table 6.2 (``evaluation/thesis_defects.py``).

Outliers: the thesis filter has no gate; ``innovation_gate`` skips an update whose squared
Mahalanobis distance exceeds it (counted in ``info["updates_gated"]``) and then also asks the
start frame's landmarks to agree.  Either way :func:`nis_check` compares the windowed NIS
with its chi-square band and puts one-line warnings into ``info["warnings"]``.

Thrun (Probabilistic Robotics) standard choices where the thesis is silent: sigma points
re-drawn for each update, ``P - K S K^T``, circular weighted means for angle entries of the
state and of the measurement, residuals wrapped to [-pi, pi), updates in detections.csv row
order.  Only numpy (and tqdm for the progress bar) here.
"""
from __future__ import annotations

import dataclasses as dc
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from fgloc.align import integrate_velocity, telemetry_at
from fgloc.errors import EstimationError
from fgloc.frames import R_L_B_from_autopilot, wrap_angle
from fgloc.stats import chi2_ppf
from fgloc.flightdata import repeated_id_rows
from fgloc.measurements import frame_times, group_by_frame
from fgloc.models import (IX_OLA, RAE_ANGLES, STATE_ANGLES, STATE_DIM, attitude_from_autopilot,
                          attitude_matrix, cartesian_to_rae, landmark_in_body, measurement_model,
                          measurement_noise, motion_model, process_noise, rae_to_cartesian, state_residual)
from fgloc.trajectory import RunInfo, Trajectory
from ukf_baseline.config import UkfConfig
from ukf_baseline.sigma_points import ScaledSigmaPoints
from ukf_baseline.ukf import UnscentedKalmanFilter
from ukf_baseline.unscented import angle_aware_mean, angle_aware_residual

ESTIMATOR = "ukf"


def psd_sqrt(P: np.ndarray) -> np.ndarray:
    """``M`` with ``M M^T = P``: Cholesky, or a symmetric eigen-square-root with negative
    eigenvalues clipped when ``P`` is only positive semi-definite (e.g. attitude entries that
    g makes exact functions of O_LA when the attitude noise is zero)."""
    try:
        return np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(0.5 * (P + P.T))
        return V * np.sqrt(np.clip(w, 0.0, None))


def initial_pose(v_B: np.ndarray, p_landmark_L: np.ndarray, rpy_ned: np.ndarray) -> tuple[np.ndarray, float]:
    """Pose from one frame's landmark vectors (eq. 6.38, Fig. 6.7 generalised; see module doc).

    Parameters
    ----------
    v_B : ndarray of shape (k, 3)
        Measured landmark corner 0 in the body frame, metres (k >= 2).
    p_landmark_L : ndarray of shape (k, 3)
        Their known positions in L, metres.
    rpy_ned : ndarray of shape (3,)
        Autopilot roll, pitch, yaw (FRD in NED) at the frame, radians.

    Returns
    -------
    x : ndarray of shape (7,), the state (position, attitude of R_L_B, o_la)
    spread : float, horizontal RMS spread of the centred layout, metres (0 means O_LA is
        unobservable from these landmarks)
    """
    v_B = np.asarray(v_B, float)
    p = np.asarray(p_landmark_L, float)
    roll, pitch, yaw = (float(a) for a in rpy_ned)
    R_ENU_B = R_L_B_from_autopilot(roll, pitch, yaw, 0.0)            # R_L_B at o_la = 0
    e = v_B @ R_ENU_B.T                                             # landmark vectors in ENU
    a = p[:, :2] - p[:, :2].mean(axis=0)                            # layout, L (centred)
    b = e[:, :2] - e[:, :2].mean(axis=0)                            # measured, ENU (centred)
    spread = float(np.sqrt(np.mean(np.sum(a * a, axis=1))))
    # Rz(o_la) a_i = b_i (spec: v_ENU = Rz(o_la) v_L): least-squares angle (Fig. 6.7 generalised)
    o_la = float(np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    R_L_B = R_L_B_from_autopilot(roll, pitch, yaw, o_la)
    p_body = np.mean(p - v_B @ R_L_B.T, axis=0)                     # eq. 6.38, averaged
    x = np.empty(STATE_DIM)
    x[0:3] = p_body
    x[3:6] = attitude_from_autopilot(roll, pitch, yaw, o_la)
    x[IX_OLA] = o_la
    return x, spread


def initial_covariance(rae: np.ndarray, p_landmark_L: np.ndarray, rpy_ned: np.ndarray, config: UkfConfig,
                       step: float = 1e-6) -> np.ndarray:
    """Prior covariance (7, 7) of :func:`initial_pose` at the start frame.

    ``J diag(sigma_rpy^2, Rm_1, ..., Rm_k) J^T`` with ``J`` the central-difference Jacobian of
    the pose w.r.t. the autopilot roll, pitch, yaw and each landmark's measured
    [range, azimuth, elevation]; times ``inflation**2``, plus the floors (see
    :class:`~ukf_baseline.config.InitialCovariance`).  The autopilot-angle sigmas are the
    process attitude sigmas (yaw, pitch, roll of R_L_B — the same noise, reordered).
    """
    rae = np.asarray(rae, float)
    k = len(rae)
    u0 = np.concatenate([np.asarray(rpy_ned, float), rae.ravel()])

    def f(u):
        return initial_pose(rae_to_cartesian(u[3:].reshape(k, 3)), p_landmark_L, u[:3])[0]

    J = np.empty((STATE_DIM, len(u0)))
    for j in range(len(u0)):
        du = np.zeros_like(u0)
        du[j] = step
        J[:, j] = state_residual(f(u0 + du), f(u0 - du)) / (2.0 * step)
    yaw_s, pitch_s, roll_s = config.process.attitude_sigma
    var_u = np.concatenate([[roll_s**2, pitch_s**2, yaw_s**2]]
                           + [np.diag(measurement_noise(config.measurement, r[0])) for r in rae])   # eq. 4.33-4.34
    c = config.initial_covariance
    P0 = c.inflation**2 * (J * var_u) @ J.T
    floor = np.zeros(STATE_DIM)
    floor[0:3] = c.min_position_sigma**2
    floor[IX_OLA] = c.min_o_la_sigma**2
    floor[3:6] = 1e-12                      # attitude is re-derived from O_LA by g at once
    P0 = P0 + np.diag(floor)
    return 0.5 * (P0 + P0.T)


def nis_check(innovations: list[dict[str, Any]], config: UkfConfig) -> dict[str, Any]:
    """Innovation consistency: the NIS (``y^T S^-1 y``, chi2(3) for a consistent filter) of the
    applied updates, averaged over consecutive windows of ``config.nis_window`` updates.

    A window whose mean is above ``nis_warn_factor`` x the 99.9 % point of chi2(3 n)/n (or below
    the 0.1 % point / factor) counts as outside; any such window gives one warning line (the
    worst window named).  Returns ``{"mean", "windows", "windows_outside", "warnings"}``.
    """
    d2 = np.array([i["mahalanobis"] for i in innovations if i["applied"]], float)
    frames = [i["frame"] for i in innovations if i["applied"]]
    out: dict[str, Any] = {"mean": float(d2.mean()) if len(d2) else None, "windows": 0,
                           "windows_outside": 0, "warnings": []}
    if len(d2) == 0:
        return out
    w = min(int(config.nis_window), len(d2))
    starts = range(0, len(d2) - w + 1, w)
    means = np.array([d2[i:i + w].mean() for i in starts])
    dof = 3.0 * w
    hi, lo = chi2_ppf(0.999, dof) / w, chi2_ppf(0.001, dof) / w
    f = config.nis_warn_factor
    outside = (means > f * hi) | (means < lo / f)
    out["windows"], out["windows_outside"] = int(len(means)), int(outside.sum())
    if outside.any():
        j = int(np.argmax(np.abs(np.log(np.maximum(means, 1e-300) / 3.0)) * outside))
        i0 = list(starts)[j]
        out["warnings"].append(
            f"ukf: inconsistent innovations: {int(outside.sum())} of {len(means)} windows of {w} updates have a "
            f"mean NIS outside {lo / f:.2g}..{f * hi:.3g} (chi2(3) 99.9 % band, x{f:g}); worst {means[j]:.3g} at "
            f"frames {frames[i0]}-{frames[i0 + w - 1]} (3 expected): wrong landmark ids, outliers or noise "
            f"settings; an innovation gate (innovation_gate, fgloc ukf --gate) rejects outliers")
    return out


@dataclass(frozen=True)
class UkfRun:
    """Everything :func:`run_ukf_detailed` computed, per camera frame (n frames).

    trajectory : the :class:`~fgloc.trajectory.Trajectory` (what :func:`run_ukf` returns)
    x : (n, 7) posterior states; P : (n, 7, 7) posterior covariances
    x_prior, P_prior : (n, 7), (n, 7, 7) after the prediction, before that frame's updates
    innovations : list of per-update dicts (frame, landmark_id, y (3,), S (3, 3),
        mahalanobis, applied) in processing order
    """

    trajectory: Trajectory
    x: np.ndarray
    P: np.ndarray
    x_prior: np.ndarray
    P_prior: np.ndarray
    innovations: list[dict[str, Any]] = field(default_factory=list)


def azimuth_eq_4_26(v_B: np.ndarray) -> np.ndarray:
    """Eq. 4.26 literally: ``alpha = pi/2 - arctan(z_B / -y_B)`` for body vector(s) (..., 3).

    No quadrant: equal to :func:`fgloc.models.cartesian_to_rae`'s ``atan2(y_B, -z_B)`` for
    y_B > 0 and to it plus pi for y_B < 0 — a jump of pi straight below the camera.  Only the
    thesis-defect switch ``defects.azimuth_eq_4_26`` uses it.
    """
    v = np.asarray(v_B, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.pi / 2 - np.arctan(v[..., 2] / -v[..., 1])            # eq. 4.26


def measurement_model_eq_4_26(x, p_landmark_L):
    """:func:`fgloc.models.measurement_model` with the azimuth of eq. 4.26 taken literally."""
    x = np.asarray(x, dtype=float)
    v_B = landmark_in_body(x[..., 0:3], attitude_matrix(x), p_landmark_L)   # eq. 4.22-4.23
    rae = cartesian_to_rae(v_B)
    rae[..., 1] = azimuth_eq_4_26(v_B)
    return rae


def _make_filter(config: UkfConfig) -> UnscentedKalmanFilter:
    points = ScaledSigmaPoints(STATE_DIM, config.alpha, config.beta, config.kappa, sqrt_method=psd_sqrt)
    hx = measurement_model_eq_4_26 if config.defects.azimuth_eq_4_26 else measurement_model
    return UnscentedKalmanFilter(
        dim_x=STATE_DIM, dim_z=3, fx=motion_model, hx=hx, points=points,
        x_mean_fn=angle_aware_mean(STATE_ANGLES), z_mean_fn=angle_aware_mean(RAE_ANGLES),
        residual_x=angle_aware_residual(STATE_ANGLES), residual_z=angle_aware_residual(RAE_ANGLES),
        vectorized=True)


def run_ukf(flight, config: UkfConfig, *, progress: bool = True) -> Trajectory:
    """Run the thesis UKF on ``flight`` (a :class:`fgloc.flight.Flight`).

    One row per camera frame (:func:`fgloc.measurements.frame_times`); telemetry at frame
    times with :func:`fgloc.align.telemetry_at` honouring ``flight.meta.time_offset``.
    Detections of landmark ids absent from the map are skipped and counted in ``info``.

    Raises
    ------
    EstimationError
        No camera frame, no known landmark ever seen, never enough landmarks to start, or
        the filter diverges (non-finite state).
    """
    return run_ukf_detailed(flight, config, progress=progress).trajectory


def run_ukf_detailed(flight, config: UkfConfig, *, progress: bool = True) -> UkfRun:
    """:func:`run_ukf` plus the per-frame states, prior/posterior covariances and innovations
    (for reports, e.g. the covariance before / after an update, thesis Fig. 7.6)."""
    src = str(flight.root)
    if flight.detections is None:
        raise EstimationError(f"{src}: no detections.csv (landmark measurements); the UKF needs them — "
                              "detect the landmarks in images/ first")
    frames, t = frame_times(flight)
    n = len(t)
    if n == 0:
        raise EstimationError(f"{src}: no camera frames (frames.csv / detections.csv are empty)")
    landmarks = flight.landmarks.by_id()
    groups, unknown_rows = group_by_frame(flight.detections, flight.camera, known_ids=landmarks.keys())
    per_frame = [groups.get(int(f)) for f in frames]
    counts = np.array([0 if g is None else len(g.landmark_id) for g in per_frame], dtype=int)
    unknown_ids = sorted({int(i) for i in np.asarray(flight.detections.landmark_id)[unknown_rows]}) if len(unknown_rows) else []
    if counts.max(initial=0) == 0:
        extra = f" ({len(unknown_rows)} detections of ids {unknown_ids} not in landmarks.yaml)" if unknown_ids else ""
        raise EstimationError(f"{src}: no known landmark is seen in any of the {n} frames{extra}; the UKF cannot start")

    offset = float(flight.meta.time_offset)
    tel = telemetry_at(flight.telemetry, t, offset)
    defects = config.defects
    lag = int(defects.attitude_lag_frames)
    rpy = tel.rpy[np.maximum(np.arange(n) - lag, 0)] if lag else tel.rpy    # defect: eq. 4.14 input late
    if defects.azimuth_eq_4_26:                                              # defect: eq. 4.26 literally
        rae_frames = [None if g is None else np.column_stack([g.rae[:, 0], azimuth_eq_4_26(g.v_B), g.rae[:, 2]])
                      for g in per_frame]
    else:
        rae_frames = [None if g is None else g.rae for g in per_frame]

    def start_consistent(x_init, P_init, rae, p_lm, rpy_k) -> bool:
        """With a gate: every landmark used for the start pose passes the gate against it."""
        f = _make_filter(config)
        f.x, f.P = x_init.copy(), P_init
        f.predict(Q=process_noise(config.process, 0.0), v_ned=np.zeros(3), rpy_ned=rpy_k, dt=0.0)
        return all(f.innovation(z, R=measurement_noise(config.measurement, z[0]), p_landmark_L=pl)[4]
                   <= config.innovation_gate for z, pl in zip(rae, p_lm))

    # ---- start frame (section 6.3): first frame with enough landmarks and a usable layout;
    # with a gate, landmarks that agree with each other (one may be left out)
    start, x0, P0 = None, None, None
    for k in np.flatnonzero(counts >= config.min_landmarks_to_start):
        g = per_frame[k]
        m = len(g.landmark_id)
        p_lm = np.stack([landmarks[int(i)].position for i in g.landmark_id])
        subsets = [np.arange(m)]
        if config.innovation_gate is not None and m > config.min_landmarks_to_start:
            subsets += [np.delete(np.arange(m), j) for j in range(m)]
        for keep in subsets:
            x_init, spread = initial_pose(g.v_B[keep], p_lm[keep], rpy[k])
            if not (spread > 1e-6 and np.all(np.isfinite(x_init))):
                continue
            P_init = initial_covariance(g.rae[keep], p_lm[keep], rpy[k], config)
            if config.innovation_gate is not None and not start_consistent(x_init, P_init, rae_frames[k][keep],
                                                                           p_lm[keep], rpy[k]):
                continue
            start, x0, P0 = int(k), x_init, P_init
            break
        if start is not None:
            break
    if start is None:
        gated = " that agree within the innovation gate" if config.innovation_gate is not None else ""
        raise EstimationError(
            f"{src}: no frame shows {config.min_landmarks_to_start} or more known landmarks at distinct "
            f"positions{gated} (most in one frame: {counts.max()}); the UKF cannot start (thesis section 6.3)")

    def displacement_ned(k0: int, k1: int) -> np.ndarray:
        """NED displacement between frames k0 < k1 (eq. 4.13's delta * v)."""
        if config.velocity == "frame":
            return (t[k1] - t[k0]) * tel.v_ned[k1]
        return integrate_velocity(flight.telemetry, float(t[k0]), float(t[k1]), offset)

    X = np.zeros((n, STATE_DIM))
    P = np.zeros((n, STATE_DIM, STATE_DIM))
    Xp = np.zeros((n, STATE_DIM))
    Pp = np.zeros((n, STATE_DIM, STATE_DIM))
    innovations: list[dict[str, Any]] = []
    n_gated = 0

    def step(ukf: UnscentedKalmanFilter, k: int, k_prev: int | None) -> None:
        nonlocal n_gated
        if k_prev is None:                                   # start: zero-length prediction
            dt_abs, v = 0.0, np.zeros(3)
            dt = 0.0
        else:
            k0, k1 = min(k, k_prev), max(k, k_prev)
            dt_abs = float(t[k1] - t[k0])
            if dt_abs <= 0.0:
                raise EstimationError(f"{src}: camera time does not increase from frame {frames[k0]} "
                                      f"(t = {t[k0]:.6f} s) to frame {frames[k1]} (t = {t[k1]:.6f} s)")
            v = displacement_ned(k0, k1) / dt_abs
            dt = dt_abs if k > k_prev else -dt_abs           # backward pass: reversed motion
        ukf.predict(Q=process_noise(config.process, dt_abs), v_ned=v, rpy_ned=rpy[k], dt=dt)  # eq. 4.15, Table 6.1 1-4
        Xp[k], Pp[k] = ukf.x, ukf.P
        g = per_frame[k]
        if g is not None:
            for j, (lm_id, z) in enumerate(zip(g.landmark_id, rae_frames[k])):                # section 6.3: per landmark
                reuse = defects.reuse_sigma_points and j == 0                                 # defect: no eq. 6.25 re-draw
                applied = ukf.update(z, R=measurement_noise(config.measurement, z[0]),        # Table 6.1 5-12
                                     p_landmark_L=landmarks[int(lm_id)].position, gate=config.innovation_gate,
                                     sigmas=ukf.sigmas_f if reuse else None)
                n_gated += not applied
                innovations.append({"frame": int(frames[k]), "landmark_id": int(lm_id), "y": ukf.y.copy(),
                                    "S": ukf.S.copy(), "mahalanobis": ukf.mahalanobis, "applied": bool(applied)})
        ukf.x[list(STATE_ANGLES)] = wrap_angle(ukf.x[list(STATE_ANGLES)])
        if not (np.all(np.isfinite(ukf.x)) and np.all(np.isfinite(ukf.P))):
            raise EstimationError(f"{src}: the UKF diverged at frame {frames[k]} (t = {t[k]:.3f} s)")
        X[k], P[k] = ukf.x, ukf.P

    bar = tqdm(total=n, desc="ukf", unit="frame", disable=None if progress else True, leave=False)
    try:
        ukf = _make_filter(config)
        ukf.x, ukf.P = x0.copy(), P0
        step(ukf, start, None)
        bar.update(1)
        for k in range(start + 1, n):                                    # forward pass
            step(ukf, k, k - 1)
            bar.update(1)
        x_end, P_end = ukf.x.copy(), ukf.P.copy()
        back = _make_filter(config)                                      # backward pass (module doc)
        back.x, back.P = X[start].copy(), P[start].copy()
        for k in range(start - 1, -1, -1):
            step(back, k, k + 1)
            bar.update(1)
    finally:
        bar.close()

    att_var = np.diagonal(P, axis1=1, axis2=2)[:, [5, 4, 3]]           # roll, pitch, yaw
    n_updates = sum(1 for i in innovations if i["applied"])
    nis = nis_check(innovations, config)
    info = RunInfo(
        unknown_id_detections=int(len(unknown_rows)), unknown_ids=unknown_ids,
        repeated_id_detections=int(len(repeated_id_rows(flight.detections))),
        init_o_la=float(x0[IX_OLA]), warnings=nis["warnings"],
        extras={
            "start_frame": int(frames[start]), "start_time": float(t[start]),
            "frames_before_start": int(start),
            "init_sigma_xyz": [float(v) for v in np.sqrt(np.diag(P0)[0:3])],
            "init_sigma_o_la": float(np.sqrt(P0[IX_OLA, IX_OLA])),
            "updates": int(n_updates), "updates_gated": int(n_gated),
            "velocity": config.velocity, "time_offset": offset,
            "alpha": config.alpha, "beta": config.beta, "kappa": config.kappa,
            "innovation_gate": config.innovation_gate,
            "thesis_defects": [k for k, v in dc.asdict(defects).items() if v],
            "nis_mean": nis["mean"], "nis_windows_outside": nis["windows_outside"],
        })
    traj = Trajectory(
        t=np.asarray(t, float), p_L=X[:, 0:3].copy(), R_L_B=attitude_matrix(X),
        position_cov=P[:, 0:3, 0:3].copy(), attitude_sigma=np.sqrt(np.clip(att_var, 0.0, None)),
        o_la=float(x_end[IX_OLA]), o_la_sigma=float(np.sqrt(max(P_end[IX_OLA, IX_OLA], 0.0))),
        landmarks_in_view=counts, estimator=ESTIMATOR, info=info)
    return UkfRun(trajectory=traj, x=X, P=P, x_prior=Xp, P_prior=Pp, innovations=innovations)
