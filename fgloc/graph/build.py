"""Build the smoother's problem from a flight: frames, initial values and every factor.

Both the batch and the fixed-lag smoother consume the same :class:`Problem`: per estimated
frame its motion factors (attitude prior; velocity-between from the previous frame) and its
landmark factors (RAE or corners), plus the global priors (O_LA, time offset, landmarks).

Time-offset estimation (issue 4, item 3; batch only): the offset is one more scalar variable
``T(0)`` entering every velocity-between factor (the integral over [t_{k-1}, t_k] + dt, whose
derivative is exactly ``v(t_k + dt) - v(t_{k-1} + dt)``) and every attitude prior (the
autopilot attitude at t_k + dt, whose derivative is the slerp's body rate).  Chosen over an
outer 1-D search with a profile likelihood because it costs one solve instead of one per
trial offset, and its sigma comes from the joint marginal, i.e. with the correlations to the
poses and O_LA accounted for; the offset enters smoothly (piecewise-linear telemetry), so
Levenberg-Marquardt from flight.yaml's value (or 0) converges for offsets of a few frame
intervals.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np
from tqdm import tqdm

from fgloc.align import integrate_velocity, telemetry_at, telemetry_gaps
from fgloc.errors import EstimationError
from fgloc.frames import R_FRD_FLU, euler_zyx_to_matrix, matrix_to_quat, quat_to_matrix, rot_z, slerp
from fgloc.graph import factors as F
from fgloc.graph import noise as N
from fgloc.graph.config import SmootherConfig
from fgloc.graph.initialise import InitialEstimate, autopilot_A, initialise
from fgloc.graph.keys import OFFSET, OLA, L, X
from fgloc.graph.vectorised import VectorisedResiduals
from fgloc.measurements import frame_times, group_by_frame
from fgloc.models import MeasurementNoise, rae_jacobian
from fgloc.stats import chi2_ppf

_R_FLU_FRD = R_FRD_FLU.T                 # the same diagonal flip, read the other way


@dataclass
class LandmarkFactor:
    """One detection's factor and what the gate needs: ``sqrt_info`` (d, d) whitens its
    unwhitened residual (``d^2 = |sqrt_info e|^2``), ``dof`` = d."""

    factor: Any
    frame_pos: int
    row: int
    landmark_id: int
    sqrt_info: np.ndarray
    dof: int
    z_rae: np.ndarray | None = None          # RAE factors: the measurement and the landmark
    p_landmark_L: np.ndarray | None = None


@dataclass
class Problem:
    """Everything a smoother needs.

    t (n,), frame (n,) : estimated frames (camera clock); initial : gtsam.Values;
    priors : global prior factors; motion : per frame, list of factors; landmarks : per frame,
    list of :class:`LandmarkFactor`; landmark_keys : id -> key (refinement on);
    gate_chi2 : rejection threshold per dof; info : counts for the summary.
    """

    t: np.ndarray
    frame: np.ndarray
    initial: gtsam.Values
    priors: list
    motion: list[list]
    landmarks: list[list[LandmarkFactor]]
    landmark_keys: dict[int, int]
    init: InitialEstimate
    estimate_offset: bool
    time_offset0: float
    gate_chi2: dict[int, float]
    evaluator: VectorisedResiduals | None = None
    info: dict = field(default_factory=dict)


class TelemetryInterpolator:
    """Fast telemetry queries for the time-offset factors (precomputed quaternions).

    Same interpolation as :func:`fgloc.align.telemetry_at` (linear velocity, slerp of
    R_NED_FRD); times are clamped into the telemetry span so an offset explored by the
    optimiser never leaves it.  ``omega_B`` is the FLU body rate of the slerp (constant per
    telemetry interval).
    """

    def __init__(self, telemetry):
        self.telemetry = telemetry
        self.t = np.asarray(telemetry.t, float)
        self.v = np.asarray(telemetry.v_ned, float)
        rpy = np.asarray(telemetry.rpy, float)
        self.q = matrix_to_quat(euler_zyx_to_matrix(rpy[:, 0], rpy[:, 1], rpy[:, 2]))
        R = quat_to_matrix(self.q)
        rel = np.einsum("nji,njk->nik", R[:-1], R[1:])
        self.omega_frd = np.array([gtsam.Rot3.Logmap(gtsam.Rot3(m)) for m in rel]) / np.diff(self.t)[:, None]

    def clamp(self, tq):
        return np.clip(tq, self.t[0], self.t[-1])

    def attitude(self, tq: float):
        """(R_NED_FRD (3, 3), omega_B (3,) FLU rad/s) at telemetry time ``tq``."""
        tq = float(self.clamp(tq))
        j = int(np.clip(np.searchsorted(self.t, tq, side="right") - 1, 0, len(self.t) - 2))
        s = (tq - self.t[j]) / (self.t[j + 1] - self.t[j])
        return quat_to_matrix(slerp(self.q[j], self.q[j + 1], s)), _R_FLU_FRD @ self.omega_frd[j]

    def delta(self, t0: float, t1: float, offset: float):
        """(integral of v_NED over [t0, t1] + offset (3,), d/d offset (3,))."""
        a, b = self.clamp(t0 + offset), self.clamp(t1 + offset)
        d = integrate_velocity(self.telemetry, float(a), float(b), 0.0)
        va = np.array([np.interp(a, self.t, self.v[:, i]) for i in range(3)])
        vb = np.array([np.interp(b, self.t, self.v[:, i]) for i in range(3)])
        return d, vb - va


def _gap_overlap(gaps, a, b):
    """(seconds of [a, b] inside telemetry gaps, the first such gap (t0, t1) or None)."""
    hit = [(g0, g1) for g0, g1 in gaps if g1 > a and g0 < b]
    return sum(min(b, g1) - max(a, g0) for g0, g1 in hit), (hit[0] if hit else None)


def build_problem(flight, config: SmootherConfig, mode: str = "batch", progress: bool = False) -> Problem:
    """Turn ``flight`` into a :class:`Problem` (see module doc).

    Bad input: no landmark ever seen -> :class:`EstimationError`; frames outside the telemetry
    span are left out and counted (``frames_outside_telemetry``); detections of ids missing
    from landmarks.yaml are skipped and counted (``unknown_id_detections``, ``unknown_ids``);
    a telemetry gap longer than ``motion.max_gap`` inside a frame interval raises (policy
    ``error``) or inflates that velocity factor's sigma and is counted (``inflate``).
    """
    t_start = time.perf_counter()
    src = str(getattr(flight, "root", "flight"))
    tel = flight.telemetry
    cam = flight.camera
    lmap = flight.landmarks
    lm_by_id = lmap.by_id()
    meas_cfg, mot = config.measurement, config.motion
    offset0 = float(getattr(flight.meta, "time_offset", 0.0) or 0.0)
    estimate_offset = bool(config.time_offset.estimate)
    if estimate_offset and mode != "batch":
        raise EstimationError("time-offset estimation is available in the batch smoother only "
                              "(set time_offset.estimate: false for --mode fixed-lag)")
    if flight.detections is None:
        raise EstimationError(f"{src}: no detections.csv - the smoother needs landmark measurements "
                              "(run the detector first)")

    frames_all, t_all = frame_times(flight)
    t_tel = np.asarray(tel.t, float)
    if len(t_tel) < 2:
        raise EstimationError(f"{tel.source}: need at least 2 telemetry rows, got {len(t_tel)}")
    for name, arr, where in (("t, v_ned or rpy", np.column_stack([t_tel, tel.v_ned, tel.rpy]), tel.source),
                             ("p_C", np.asarray(flight.detections.p_C, float), f"{src}: detections")):
        bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        if len(bad):
            raise EstimationError(f"{where}: row {int(bad[0])} (0-based data row) has a non-finite {name} value "
                                  f"({len(bad)} such rows)")
    inside = (t_all + offset0 >= t_tel[0] - 1e-9) & (t_all + offset0 <= t_tel[-1] + 1e-9)
    frames, t = frames_all[inside], t_all[inside]
    if len(t) == 0:
        raise EstimationError(f"{src}: no camera frame lies inside the telemetry span "
                              f"[{t_tel[0]:.3f}, {t_tel[-1]:.3f}] s (time_offset {offset0:g} s)")
    if np.any(np.diff(t) <= 0):
        raise EstimationError(f"{src}: frame times are not strictly increasing")
    n = len(t)

    meas, unknown_rows = group_by_frame(flight.detections, cam, known_ids=set(lm_by_id))
    unknown_ids = sorted({int(i) for i in np.asarray(flight.detections.landmark_id)[unknown_rows]})
    pos_of = {int(f): k for k, f in enumerate(frames)}
    per_frame = [meas.get(int(f)) for f in frames]
    n_seen = np.array([0 if m is None else len(m.landmark_id) for m in per_frame])
    if n_seen.sum() == 0:
        why = (f"; {len(unknown_rows)} detections had ids missing from landmarks.yaml ({unknown_ids})"
               if len(unknown_rows) else "")
        raise EstimationError(f"{src}: no landmark was seen in any frame inside the telemetry span{why}")
    dropped_det = sum(len(m.landmark_id) for f, m in meas.items() if f not in pos_of)

    # ---- telemetry at the frames, gaps, dead reckoning
    sample = telemetry_at(tel, t, offset0)
    rpy = sample.rpy
    gaps = telemetry_gaps(tel, mot.max_gap)
    interp = TelemetryInterpolator(tel)
    deltas = np.array([integrate_velocity(tel, float(t[k - 1]), float(t[k]), offset0)        # eq. 4.13
                       for k in range(1, n)]).reshape(-1, 3)
    d_ned = np.concatenate([np.zeros((1, 3)), np.cumsum(deltas, axis=0)])

    # ---- initial values
    det_frame = np.concatenate([np.full(len(m.landmark_id), k) for k, m in enumerate(per_frame) if m is not None])
    det_id = np.concatenate([m.landmark_id for m in per_frame if m is not None])
    det_v = np.concatenate([m.v_B for m in per_frame if m is not None])
    vision = None
    if flight.detections.corners_px is not None:
        det_px = np.concatenate([m.corners_px for m in per_frame if m is not None])
        vision = (det_px, np.array([lm_by_id[int(i)].yaw for i in det_id]), lmap.corners_own(), cam)
    init = initialise(t, rpy, d_ned, (det_frame, det_id, det_v),
                      {i: lm.position for i, lm in lm_by_id.items()}, config.initialisation, vision)

    values = gtsam.Values()
    for k in range(n):
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3(init.R_L_B[k]), init.p_L[k]))
    values.insert(OLA, np.array([init.o_la]))
    ola_sigma = config.o_la.prior_sigma if init.o_la_source != "none" else config.o_la.unobserved_prior_sigma
    priors = [F.scalar_prior_factor(OLA, init.o_la, ola_sigma)]
    if estimate_offset:
        values.insert(OFFSET, np.array([offset0]))
        priors.append(F.scalar_prior_factor(OFFSET, offset0, config.time_offset.prior_sigma))

    landmark_keys: dict[int, int] = {}
    seen_ids = sorted({int(i) for i in det_id})
    if config.refinement.enabled:
        sig = lmap.placement_sigma if lmap.placement_sigma else config.refinement.placement_sigma
        for i in seen_ids:
            landmark_keys[i] = L(i)
            values.insert(L(i), np.asarray(lm_by_id[i].position, float))
            priors.append(gtsam.PriorFactorPoint3(L(i), np.asarray(lm_by_id[i].position, float),
                                                  gtsam.noiseModel.Isotropic.Sigma(3, sig)))

    # ---- motion factors
    ev = None if estimate_offset else VectorisedResiduals()
    A_all = autopilot_A(rpy)                           # R_L_B = Rz(o_la)^T A, all frames at once
    white = mot.velocity_noise == "samples"
    idx_w, w_w = N.interpolation_weights(t_tel, t + offset0)
    motion: list[list] = [[] for _ in range(n)]
    n_gap = 0
    for k in range(n):
        att_cov = N.attitude_prior_covariance(rpy[k], mot.attitude_sigma)
        if white:                                   # slerp of two noisy samples averages them
            att_cov = att_cov * float(np.sum(w_w[k] ** 2))
        att_noise = N.gaussian_model(att_cov)
        if estimate_offset:
            tk = float(t[k])
            fac = F.attitude_prior_factor(att_noise, X(k), OLA, key_offset=OFFSET,
                                          rpy_fn=lambda dt, tk=tk: interp.attitude(tk + dt))
        else:
            fac = F.attitude_prior_factor(att_noise, X(k), OLA, rpy[k], evaluator=ev, A=A_all[k])
        motion[k].append(fac)
        if k == 0:
            continue
        a, b = t[k - 1] + offset0, t[k] + offset0
        if white:
            _, w = N.trapezoid_weights(t_tel, a, b)
            sig = np.asarray(mot.velocity_sigma, float) * np.sqrt(np.sum(w**2))
            sig = np.maximum(sig, mot.min_position_sigma)
        else:
            sig = N.velocity_between_sigma(b - a, mot.velocity_sigma, mot.min_position_sigma)   # eq. 4.17
        g, gap = _gap_overlap(gaps, a, b)
        if g > 0:
            if mot.gap_policy == "error":
                raise EstimationError(
                    f"{tel.source}: telemetry gap of {gap[1] - gap[0]:.3f} s ({gap[0]:.3f}-{gap[1]:.3f} s, longer "
                    f"than motion.max_gap = {mot.max_gap:g} s) "
                    f"between frames {int(frames[k - 1])} and {int(frames[k])} (t = {t[k - 1]:.3f}-{t[k]:.3f} s); "
                    "set motion.gap_policy: inflate to bridge it with a growing covariance")
            sig = np.sqrt(sig**2 + (mot.gap_velocity_sigma * g) ** 2)
            n_gap += 1
        vel_noise = gtsam.noiseModel.Diagonal.Sigmas(sig)
        if estimate_offset:
            t0, t1 = float(t[k - 1]), float(t[k])
            fac = F.velocity_between_factor(vel_noise, X(k - 1), X(k), OLA, key_offset=OFFSET,
                                            delta_fn=lambda dt, t0=t0, t1=t1: interp.delta(t0, t1, dt))
        else:
            fac = F.velocity_between_factor(vel_noise, X(k - 1), X(k), OLA, deltas[k - 1], evaluator=ev)
        motion[k].append(fac)

    # ---- landmark factors
    model = meas_cfg.model
    pixel_sigma = float(cam.pixel_sigma) if cam.pixel_sigma else meas_cfg.pixel_sigma
    corners_own = lmap.corners_own()
    thesis_noise = MeasurementNoise(meas_cfg.thesis.range_c, meas_cfg.thesis.azimuth_sigma,
                                    meas_cfg.thesis.elevation_sigma)
    R_bc = np.asarray(cam.R_body_camera, float)
    if model == "corners":
        if flight.detections.corners_px is None:
            raise EstimationError(f"{src}: measurement model 'corners' needs the corner columns "
                                  "u0,v0..u11,v11 in detections.csv")
        dist = np.zeros(5)
        dist[:min(5, len(cam.dist))] = np.asarray(cam.dist, float)[:5]
        if len(cam.dist) > 5 and np.any(np.asarray(cam.dist)[5:] != 0) or dist[4] != 0:
            raise EstimationError(f"{src}: measurement model 'corners' uses gtsam.Cal3DS2 (k1, k2, p1, p2); "
                                  f"camera.yaml has k3 or higher terms {list(cam.dist)} - use 'propagated'")
        K = np.asarray(cam.K, float)
        calib = gtsam.Cal3DS2(K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2], *dist[:4])
        bTc = gtsam.Pose3(gtsam.Rot3(R_bc), np.asarray(cam.t_body_camera, float))
        corner_noise = gtsam.noiseModel.Isotropic.Sigma(2 * len(corners_own), pixel_sigma)
    dof = 2 * len(corners_own) if model == "corners" else 3
    gate_chi2 = {dof: chi2_ppf(config.robust.gate_probability, dof)}
    rb = config.robust
    k_eff = rb.k * np.sqrt(dof / 3.0)        # the same share of clean residuals below it at any dof
    landmarks: list[list[LandmarkFactor]] = [[] for _ in range(n)]
    yaw_R = {i: rot_z(lm.yaw) for i, lm in lm_by_id.items()}
    if model == "propagated":                       # all detections at once
        t_bc = np.asarray(cam.t_body_camera, float)
        R_C_lm = np.array([R_bc.T @ init.R_L_B[k].T @ yaw_R[int(i)] for k, i in zip(det_frame, det_id)])
        cov_C = N.pnp_translation_covariance_batch((det_v - t_bc) @ R_bc, R_C_lm, corners_own, cam.K, cam.dist,
                                                   pixel_sigma)
        J = rae_jacobian(det_v)
        cov_all = J @ (R_bc @ cov_C @ R_bc.T) @ np.swapaxes(J, 1, 2)
    elif model == "thesis":
        det_rae = np.concatenate([m.rae for m in per_frame if m is not None])
        cov_all = np.array([N.thesis_rae_covariance(z, thesis_noise) for z in det_rae])     # eq. 4.33-4.34
    if model != "corners":
        sqrt_info_all = np.swapaxes(np.linalg.cholesky(np.linalg.inv(cov_all)), 1, 2)
    j_det = 0
    for k in tqdm(range(n), desc="build graph", unit="frame", disable=not progress or None, leave=False):
        m = per_frame[k]
        if m is None:
            continue
        for i, lid in enumerate(m.landmark_id):
            lid = int(lid)
            lm = lm_by_id[lid]
            key = landmark_keys.get(lid)
            if model == "corners":
                base = corner_noise
                sqrt_info = np.eye(dof) / pixel_sigma
                fac = F.corner_factor(N.robust_model(base, rb.kernel, k_eff), X(k), m.corners_px[i], corners_own,
                                      yaw_R[lid], bTc, calib, p_landmark_L=lm.position, landmark_key=key)
            else:
                base = N.gaussian_model(cov_all[j_det])
                sqrt_info = sqrt_info_all[j_det]
                fac = F.rae_factor(N.robust_model(base, rb.kernel, k_eff), X(k), m.rae[i],
                                   p_landmark_L=lm.position, landmark_key=key, evaluator=ev)
            j_det += 1
            rae_data = (None, None) if model == "corners" else (m.rae[i], np.asarray(lm.position, float))
            landmarks[k].append(LandmarkFactor(fac, k, int(m.rows[i]), lid, sqrt_info, dof, *rae_data))

    info = {
        "frames_total": int(len(frames_all)),
        "frames_estimated": int(n),
        "frames_outside_telemetry": int((~inside).sum()),
        "detections_outside_telemetry": int(dropped_det),
        "frames_with_landmarks": int((n_seen > 0).sum()),
        "detections": int(n_seen.sum()),
        "landmarks_seen": seen_ids,
        "unknown_id_detections": int(len(unknown_rows)),
        "unknown_ids": unknown_ids,
        "telemetry_gaps_bridged": int(n_gap),
        "measurement_model": model,
        "pixel_sigma": pixel_sigma,
        "robust_kernel": rb.kernel,
        "robust_k": float(k_eff),
        "gate_chi2": gate_chi2[dof],
        "init_o_la": init.o_la,
        "init_detections_agreeing": int(init.agreeing.sum()),
        "o_la_observable": bool(init.ola_observable),
        "init_o_la_source": init.o_la_source,
        "o_la_prior_sigma": float(ola_sigma),
        "init_ippe_second_chosen": int(init.ippe_second_chosen),
        "velocity_noise": mot.velocity_noise,
        "build_s": time.perf_counter() - t_start,
    }
    return Problem(t=t, frame=frames, initial=values, priors=priors, motion=motion, landmarks=landmarks,
                   landmark_keys=landmark_keys, init=init, estimate_offset=estimate_offset,
                   time_offset0=offset0, gate_chi2=gate_chi2, evaluator=ev, info=info)
