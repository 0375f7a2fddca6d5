"""Build the smoother's problem from a flight: frames, initial values and every factor.

Both the batch and the fixed-lag smoother consume the same :class:`Problem`: per estimated
frame its motion factors (attitude prior; velocity-between from the previous frame) and its
landmark factors (RAE or corners), plus the priors of the global variables (O_LA and, with
calibration on, the time offset, velocity latency, camera misalignment, landmark positions and
readout time; :mod:`fgloc.graph.keys`).

Calibration (on by default, ``calibration.enabled``): the time offset is found from scratch by
the coarse search of :mod:`fgloc.graph.calibration` and refined as the variable ``T(0)``, which
enters every attitude prior (the autopilot attitude at ``t_k + T``, derivative from the body
rate) and every velocity factor (the telemetry integral over the interval shifted by
``T + D``, derivative ``v(b) - v(a)``); one solve refines it jointly with everything else,
so its sigma comes from the joint marginal.  The landmark factors carry the misalignment
``M(0)``, the landmarks ``L(j)`` (whenever landmarks.yaml gives a placement_sigma) and the
rolling shutter (camera.yaml ``readout_time``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import gtsam
import numpy as np
from tqdm import tqdm

from fgloc import camera as camera_model
from fgloc.align import TelemetryTrack, telemetry_gaps
from fgloc.errors import EstimationError
from fgloc.frames import autopilot_A, so3_exp
from fgloc.graph import calibration as C
from fgloc.graph import factors as F
from fgloc.graph import noise as N
from fgloc.graph.config import SmootherConfig
from fgloc.graph.evaluator import AttitudeRows, FactorSet, LandmarkRows, Variables, VelocityRows
from fgloc.graph.initialise import InitialEstimate, initialise, reidentify
from fgloc.graph.keys import SINGLE, GraphKeys
from fgloc.measurements import frame_times, group_by_frame
from fgloc.models import MeasurementNoise, rae_jacobian
from fgloc.stats import chi2_ppf


@dataclass
class LandmarkFactor:
    """One detection's factor and what the gate needs: ``dof`` = d, ``index`` its row in the
    :class:`~fgloc.graph.evaluator.LandmarkRows` (and in :attr:`Problem.landmark_sqrt_info`,
    which whitens its residual: ``d^2 = |S e|^2``)."""

    factor: object
    frame_pos: int
    row: int
    landmark_id: int
    dof: int
    index: int


#: The prior sigma of a pinned component, as a share of its prior sigma.
PIN_SCALE = 1e-6


@dataclass
class CalibrationPrior:
    """The prior of one calibration constant: its key, mean (a vector; the misalignment's
    rotation vector) and per-component sigma.  ``pinnable``: a loose guard prior, whose
    components the flight does not observe are pinned at the mean (the observability check);
    False for a prior that is the constant's known uncertainty (the lens calibration's), kept
    so that it reaches the poses' covariances."""

    key: int
    mean: np.ndarray
    sigma: np.ndarray
    pinnable: bool = True
    rotation: bool = False

    def factor(self, pinned=None):
        """The prior factor; components in ``pinned`` (bool mask) held at the mean."""
        sig = self.sigma if pinned is None else np.where(pinned, self.sigma * PIN_SCALE, self.sigma)
        noise = gtsam.noiseModel.Diagonal.Sigmas(sig)
        if self.rotation:
            return gtsam.PriorFactorRot3(self.key, gtsam.Rot3.Expmap(self.mean), noise)
        return gtsam.PriorFactorVector(self.key, self.mean, noise)

    def reset(self, values, pinned) -> None:
        """Put the pinned components of this constant in ``values`` back at the mean."""
        if self.rotation:
            cur = gtsam.Rot3.Logmap(values.atRot3(self.key))
            values.update(self.key, gtsam.Rot3.Expmap(np.where(pinned, self.mean, cur)))
        else:
            values.update(self.key, np.where(pinned, self.mean, values.atVector(self.key)))


#: The neighbour frames (steps from frame k) of each rolling-shutter interpolation: the quartic
#: through k-2 .. k+2, the cubic through k-1 .. k+2 or the quadratic through k-1, k, k+1.
SHUTTER_NEIGHBOURS = {"quartic": (-2, -1, 1, 2), "cubic": (-1, 1, 2), "quadratic": (-1, 1)}

#: At most this many rounds of id correction and initialisation (each corrects the ids with the
#: start the previous ones gave).
REIDENTIFY_ROUNDS = 4


@dataclass
class Problem:
    """Everything a smoother needs.

    t (n,), frame (n,) : estimated frames (camera clock); initial : gtsam.Values; priors :
    prior factors of the global variables; motion : per frame, list of factors; landmarks :
    per frame, list of :class:`LandmarkFactor`; factors : the :class:`FactorSet` they come
    from; variables : which calibration variables exist; prior_sigma : name -> prior sigma of
    each calibration constant (for the observability check); gate_chi2 : rejection threshold
    per dof; warnings : one-line strings; info : counts for the summary.  attitude_sqrt_info
    (n, 3, 3), velocity_sqrt_info (n - 1, 3, 3), landmark_sqrt_info (m, d, d) in the order of
    :class:`LandmarkRows`, robust (kernel, k): the factors' whitening and kernel, so the
    graph's error can be summed from one vectorised evaluation (``smoother.graph_error``).
    """

    t: np.ndarray
    frame: np.ndarray
    initial: gtsam.Values
    priors: list
    motion: list[list]
    landmarks: list[list[LandmarkFactor]]
    factors: FactorSet
    variables: Variables
    init: InitialEstimate
    gate_chi2: dict[int, float]
    constants: dict[str, CalibrationPrior] = field(default_factory=dict)
    pinned: dict[str, np.ndarray] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    attitude_sqrt_info: np.ndarray | None = None
    velocity_sqrt_info: np.ndarray | None = None
    landmark_sqrt_info: np.ndarray | None = None
    robust: tuple[str, float] = ("none", 0.0)

    @property
    def landmark_keys(self) -> dict[int, int]:
        return self.variables.landmark_keys


def _check_finite(flight, tel, src):
    t_tel = np.asarray(tel.t, float)
    if len(t_tel) < 2:
        raise EstimationError(f"{tel.source}: need at least 2 telemetry rows, got {len(t_tel)}")
    for name, arr, where in (("t, v_ned or rpy", np.column_stack([t_tel, tel.v_ned, tel.rpy]), tel.source),
                             ("p_C", np.asarray(flight.detections.p_C, float), f"{src}: detections")):
        bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        if len(bad):
            raise EstimationError(f"{where}: row {int(bad[0])} (0-based data row) has a non-finite {name} value "
                                  f"({len(bad)} such rows)")


def utc_time_offset(flight) -> float:
    """The camera-telemetry offset to start from (spec section 1): flight.yaml's
    ``time_offset`` when it declares one; else, when both clocks' UTC origins are known
    (flight.yaml ``time_origin_unix``, the telemetry log's GPS or system time), their
    difference ``time_origin_unix - unix_offset`` (a frame at camera time t is at UTC
    t + time_origin_unix, i.e. at telemetry time t + time_origin_unix - unix_offset); else 0."""
    declared = float(getattr(flight.meta, "time_offset", 0.0) or 0.0)
    origin = getattr(flight.meta, "time_origin_unix", None)
    unix = getattr(flight.telemetry, "unix_offset", None)
    if declared == 0.0 and origin is not None and unix is not None:
        return float(origin) - float(unix)
    return declared


def _calibration_start(flight, config, per_det, track, t_all, frames_all, src, start):
    """(offset, latency, CoarseOffset or None): the time offset the graph starts from."""
    declared = utc_time_offset(flight)
    cal = config.calibration
    if start and "time_offset" in start:
        return float(start["time_offset"]), float(start.get("velocity_latency", 0.0)), None
    if not (cal.enabled and cal.time_offset.estimate) or flight.detections.corners_px is None:
        return declared, 0.0, None
    det_frame, det_id, det_px = per_det
    pos = np.searchsorted(frames_all, det_frame)
    lm_by_id = flight.landmarks.by_id()
    R_ned_frd, _ = track.attitude(t_all[pos] + declared)
    vf, R_vis, p_vis = C.vision_poses(pos, det_px, C.landmark_yaws(det_id, lm_by_id),
                                      np.array([lm_by_id[int(i)].position for i in det_id], float),
                                      flight.landmarks.corners_own(), flight.camera, autopilot_A(R_ned_frd))
    coarse = C.coarse_time_offset(track, t_all, vf, R_vis, p_vis, declared, cal.time_offset.search_range,
                                  cal.time_offset.search_step)
    return coarse.offset, coarse.latency if cal.velocity_latency.estimate else 0.0, coarse


def build_problem(flight, config: SmootherConfig, mode: str = "batch", progress: bool = False,
                  start: dict | None = None, keys: GraphKeys = SINGLE, prior_from: dict | None = None) -> Problem:
    """Turn ``flight`` into a :class:`Problem` (see module doc).

    ``start``: calibration results of an earlier run (summary.json ``calibration``) to start
    from instead of searching (the fixed-lag smoother holds them).  ``keys``: the variables' keys
    (:class:`fgloc.graph.keys.GraphKeys`; a graph of several flights gives each its own and
    shares the site's and drone's).  ``prior_from``: a campaign's posterior (the ``calibration``
    of ``fgloc campaign``'s summary.json; batch mode): the lens, readout and landmark positions
    and yaws it estimated, with their sigmas, are their priors here instead of camera.yaml's
    and landmarks.yaml's (each marginally: the campaign's correlations are not carried).  Bad input: no landmark ever seen -> :class:`EstimationError`;
    frames outside the telemetry span are left out and counted (``frames_outside_telemetry``);
    detections of ids missing from landmarks.yaml are skipped and counted
    (``unknown_id_detections``, ``unknown_ids``); a telemetry gap longer than
    ``motion.max_gap`` inside a frame interval raises (policy ``error``) or inflates that
    velocity factor's sigma and is counted (``inflate``).
    """
    t_start = time.perf_counter()
    src = str(getattr(flight, "root", "flight"))
    tel, cam, lmap = flight.telemetry, flight.camera, flight.landmarks
    lm_by_id = lmap.by_id()
    meas_cfg, mot, cal = config.measurement, config.motion, config.calibration
    if flight.detections is None:
        raise EstimationError(f"{src}: no detections.csv - the smoother needs landmark measurements "
                              "(run the detector first)")
    _check_finite(flight, tel, src)
    track = TelemetryTrack(tel)
    t_tel = track.t
    frames_all, t_all = frame_times(flight)
    if np.any(np.diff(t_all) <= 0):
        raise EstimationError(f"{src}: frame times are not strictly increasing")

    meas, unknown_rows = group_by_frame(flight.detections, cam, known_ids=set(lm_by_id))
    unknown_ids = sorted({int(i) for i in np.asarray(flight.detections.landmark_id)[unknown_rows]})
    known = [m for f, m in sorted(meas.items())]
    if not known:
        why = (f"; {len(unknown_rows)} detections had ids missing from landmarks.yaml ({unknown_ids})"
               if len(unknown_rows) else "")
        raise EstimationError(f"{src}: no landmark was seen in any frame{why}")
    per_det = None
    if flight.detections.corners_px is not None:
        per_det = (np.concatenate([np.full(len(m.landmark_id), m.frame) for m in known]),
                   np.concatenate([m.landmark_id for m in known]),
                   np.concatenate([m.corners_px for m in known]))
    offset0, latency0, coarse = _calibration_start(flight, config, per_det, track, t_all, frames_all, src, start)

    inside = (t_all + offset0 >= t_tel[0] - 1e-9) & (t_all + offset0 <= t_tel[-1] + 1e-9)
    frames, t = frames_all[inside], t_all[inside]
    if len(t) == 0:
        raise EstimationError(f"{src}: no camera frame lies inside the telemetry span "
                              f"[{t_tel[0]:.3f}, {t_tel[-1]:.3f}] s (time_offset {offset0:g} s)")
    n = len(t)
    pos_of = {int(f): k for k, f in enumerate(frames)}
    per_frame = [meas.get(int(f)) for f in frames]
    n_seen = np.array([0 if m is None else len(m.landmark_id) for m in per_frame])
    if n_seen.sum() == 0:
        raise EstimationError(f"{src}: no landmark was seen in any frame inside the telemetry span "
                              f"[{t_tel[0]:.3f}, {t_tel[-1]:.3f}] s (time_offset {offset0:g} s)")
    dropped_det = sum(len(m.landmark_id) for f, m in meas.items() if f not in pos_of)

    # ---- telemetry at the frames
    R_ned_frd, w_frd = track.attitude(t + offset0)
    A_all = autopilot_A(R_ned_frd)
    omega_B = F.frd_to_flu_rate(w_frd)
    rpy = np.stack(_rpy(R_ned_frd), -1)
    deltas, _ = track.displacement(t[:-1] + offset0 + latency0, t[1:] + offset0 + latency0)    # eq. 4.13
    d_ned = np.concatenate([np.zeros((1, 3)), np.cumsum(deltas, axis=0)])

    # ---- which calibration variables
    rs = cal.rolling_shutter
    readout0 = float(cam.readout_time or 0.0)
    if start and start.get("readout_time") is not None:
        readout0 = float(start["readout_time"])
    placement = lmap.placement_sigma if lmap.placement_sigma else config.refinement.placement_sigma
    refine = (config.refinement.enabled is True
              or (config.refinement.enabled == "auto" and cal.enabled and lmap.placement_sigma is not None))
    # Fixed-lag: a calibration the window cannot hold steady.  A constant kept alive as a
    # variable is linearised into the marginals of every frame leaving the window at its
    # estimate of that moment, so one that starts far from its value (the misalignment from
    # zero) drags the trajectory.  Started from an earlier (batch) run's calibration, the
    # fixed-lag smoother carries each constant at that run's value: as a variable whose prior
    # is that run's posterior (``fixed_lag.calibration: prior``, so its uncertainty reaches the
    # poses' covariances; not the misalignment and O_LA, see _carried_sigmas) or held fixed
    # (``fixed``).  Without one it estimates the time offset (and latency) alive, as O_LA, and
    # leaves the misalignment out (warned).
    held = mode != "batch" and bool(start)
    carried = _carried_sigmas(start) if held and config.fixed_lag.calibration == "prior" else {}
    m0 = np.asarray((start or {}).get("camera_misalignment", np.zeros(3)), float)
    var = Variables(offset=cal.enabled and cal.time_offset.estimate and (not held or "time_offset" in carried),
                    latency=cal.enabled and cal.velocity_latency.estimate and (not held or "velocity_latency" in carried),
                    misalignment=cal.enabled and cal.misalignment.estimate and mode == "batch",
                    readout=(cal.enabled and rs.model and rs.estimate_readout
                             and (not held or "readout_time" in carried)),
                    offset0=offset0, latency0=latency0, readout0=readout0 if (cal.enabled and rs.model) else 0.0,
                    misalignment0=so3_exp(m0) if cal.enabled else np.eye(3))
    if held:
        refine = False                                   # the map as the earlier run refined it
    post = prior_from if (prior_from and mode == "batch" and cal.enabled) else {}
    if post.get("landmark_offsets_sigma"):
        refine = True                                    # the site's map as a campaign refined it
    plumb_bob = cam.distortion_model == "plumb_bob"
    var.intrinsics = (cal.enabled and cal.intrinsics.estimate and _measurement_model(meas_cfg, flight) == "corners"
                      and plumb_bob and (not held or "intrinsics" in carried))
    if held and plumb_bob and (start or {}).get("intrinsics"):
        # the lens as the earlier run refined it
        held_lens = camera_model.with_intrinsics(cam, [float(start["intrinsics"][k]) for k in camera_model.INTRINSICS])
        cam = replace(cam, K=held_lens.K, dist=held_lens.dist)
    shutter = cal.enabled and rs.model and (readout0 > 0 or var.readout)
    warnings = []
    if cal.enabled and cal.misalignment.estimate and not var.misalignment and not held:
        warnings.append("camera_misalignment: not estimated by the fixed-lag smoother without a start "
                        "(pass --calibration with the summary.json of a batch run)")

    # ---- initial values
    det_frame = np.concatenate([np.full(len(m.landmark_id), k) for k, m in enumerate(per_frame) if m is not None])
    det_id = np.concatenate([m.landmark_id for m in per_frame if m is not None])
    det_v = np.concatenate([m.v_B for m in per_frame if m is not None])
    det_rows = np.concatenate([m.rows for m in per_frame if m is not None])
    det_px = None
    vision = None
    if flight.detections.corners_px is not None:
        det_px = np.concatenate([m.corners_px for m in per_frame if m is not None])
        vision = (det_px, C.landmark_yaws(det_id, lm_by_id), lmap.corners_own(), cam)
    lm_pos = {i: lm.position for i, lm in lm_by_id.items()}
    init = initialise(t, rpy, d_ned, (det_frame, det_id, det_v), lm_pos, config.initialisation, vision)
    read_id = det_id
    for _ in range(REIDENTIFY_ROUNDS if config.initialisation.reidentify else 0):
        new_id = reidentify(init, det_frame, det_id, det_v, lm_pos, config.initialisation.cluster_radius)
        if np.array_equal(new_id, det_id):
            break
        det_id = new_id                                      # misread ids: start again with the corrected ones
        init = initialise(t, rpy, d_ned, (det_frame, det_id, det_v), lm_pos, config.initialisation, vision)
    relabelled = det_id != read_id

    values = gtsam.Values()
    for k in range(n):
        values.insert(keys.pose(k), gtsam.Pose3(gtsam.Rot3(init.R_L_B[k]), init.p_L[k]))
    ola_sigma = config.o_la.prior_sigma if init.o_la_source != "none" else config.o_la.unobserved_prior_sigma
    o_la0 = init.o_la
    held_ola = None
    if held and start.get("landmark_alignment_sigma"):
        # O_LA trades with the misalignment about the vertical: held with it, at the value and
        # sigma of the run that estimated both
        o_la0, held_ola = float(start["landmark_alignment_angle"]), float(start["landmark_alignment_sigma"])
        ola_sigma = held_ola * PIN_SCALE
    values.insert(keys.ola, np.array([o_la0]))
    priors = [F.scalar_prior_factor(keys.ola, o_la0, ola_sigma)]
    constants: dict[str, CalibrationPrior] = {}
    pinned: dict[str, np.ndarray] = {}

    def prior(name, key, mean, sigma, pinnable=True, rotation=False):
        """The constant's prior: the configured one, or the earlier run's posterior it carries."""
        if name in carried:
            sigma, pinnable = carried[name], False
            mask = np.asarray((start.get("calibration_pinned") or {}).get(name, np.zeros(len(sigma), bool)), bool)
            if mask.any():
                pinned[name] = mask
        constants[name] = CalibrationPrior(key, np.asarray(mean, float), np.asarray(sigma, float), pinnable, rotation)

    if var.offset:
        values.insert(keys.offset, np.array([offset0]))
        if coarse is not None and coarse.attitude_cue is None:
            # the camera saw too little rotation to time it against the autopilot: the graph's own
            # curvature in T then comes from the telemetry's noise, not from the flight.  Held at
            # flight.yaml's value, with the spread of the range searched (uniform) as its sigma
            prior("time_offset", keys.offset, [offset0], [cal.time_offset.search_range / np.sqrt(3.0)])
            pinned["time_offset"] = np.array([True])
        else:
            prior("time_offset", keys.offset, [offset0], [cal.time_offset.prior_sigma])
    if var.latency:
        values.insert(keys.latency, np.array([latency0]))
        prior("velocity_latency", keys.latency, [latency0], [cal.velocity_latency.prior_sigma])
    if var.misalignment:
        m0 = np.asarray((start or {}).get("camera_misalignment", np.zeros(3)), float)
        values.insert(keys.misalignment, gtsam.Rot3.Expmap(m0))
        prior("camera_misalignment", keys.misalignment, m0, np.full(3, cal.misalignment.prior_sigma), rotation=True)
    if var.intrinsics:
        k0, k_sigma = camera_model.intrinsics_vector(cam), lens_prior_sigma(cam, cal.intrinsics.prior_sigma)
        if post.get("intrinsics") and post.get("intrinsics_sigma"):
            k0 = np.array([float(post["intrinsics"][k]) for k in camera_model.INTRINSICS])
            k_sigma = np.array([float(post["intrinsics_sigma"][k]) for k in camera_model.INTRINSICS])
        values.insert(keys.lens, k0)
        prior("intrinsics", keys.lens, k0, k_sigma, pinnable=False)
    if var.readout:
        r_sigma = rs.readout_prior_sigma
        if post.get("readout_time") is not None and post.get("readout_time_sigma"):
            readout0, r_sigma = float(post["readout_time"]), float(post["readout_time_sigma"])
        values.insert(keys.readout, np.array([readout0]))
        prior("readout_time", keys.readout, [readout0], [r_sigma])
    seen_ids = sorted({int(i) for i in det_id})
    if refine:
        offs, offs_sig = post.get("landmark_offsets") or {}, post.get("landmark_offsets_sigma") or {}
        yoffs, yoffs_sig = post.get("landmark_yaw_offsets") or {}, post.get("landmark_yaw_offsets_sigma") or {}
        prior_offsets, prior_yaw_offsets = {}, {}
        for i in seen_ids:
            var.landmark_keys[i] = keys.landmark(i)
            p0 = np.asarray(lm_by_id[i].position, float)
            noise = gtsam.noiseModel.Isotropic.Sigma(3, placement)
            if str(i) in offs and str(i) in offs_sig:
                prior_offsets[str(i)] = np.asarray(offs[str(i)], float)
                p0 = p0 + prior_offsets[str(i)]
                noise = gtsam.noiseModel.Diagonal.Sigmas(np.maximum(np.asarray(offs_sig[str(i)], float), 1e-9))
            values.insert(keys.landmark(i), p0)
            priors.append(gtsam.PriorFactorPoint3(keys.landmark(i), p0, noise))
            if _measurement_model(meas_cfg, flight) == "corners":        # the sheet's yaw turns its corners
                var.yaw_keys[i] = keys.yaw(i)
                y0, y_sig = lm_by_id[i].yaw, config.refinement.yaw_sigma
                if str(i) in yoffs and str(i) in yoffs_sig:
                    prior_yaw_offsets[str(i)] = float(yoffs[str(i)])
                    y0, y_sig = y0 + float(yoffs[str(i)]), max(float(yoffs_sig[str(i)]), 1e-12)
                values.insert(keys.yaw(i), np.array([y0]))
                priors.append(F.scalar_prior_factor(keys.yaw(i), y0, y_sig))

    # ---- factor rows
    W = cal.time_offset.rate_window
    att_rows = AttitudeRows(k=np.arange(n), t=t, A0=A_all,
                            omega0=F.frd_to_flu_rate(track.smoothed_rate(t + offset0, W)))
    s0 = offset0 + latency0
    vel_rows = VelocityRows(prev=np.arange(n - 1), cur=np.arange(1, n), t_prev=t[:-1], t_cur=t[1:],
                            delta0=deltas.reshape(-1, 3),
                            rate0=(track.smoothed_velocity(t[1:] + s0, W)
                                   - track.smoothed_velocity(t[:-1] + s0, W)).reshape(-1, 3))
    model = _measurement_model(meas_cfg, flight)
    corners_own = lmap.corners_own()
    H_img = float(cam.image_size[1])
    if model == "corners":
        if det_px is None:
            raise EstimationError(f"{src}: measurement model 'corners' needs the corner columns "
                                  "u0,v0..u11,v11 in detections.csv")
        corner_lens = camera_model.Lens(cam.K, cam.dist, cam.distortion_model)   # fgloc.camera projects
        rows_v = det_px[:, :, 1]
        z = det_px
        offsets = C.offsets_in_L(det_id, lm_by_id, corners_own,
                                 _start_yaws(start, det_id) if held else 0.0)
    else:
        corner_lens = None
        if det_px is not None:
            rows_v = (det_px[:, :, 1].mean(axis=1) if rs.rae_row == "centroid" else det_px[:, 0, 1])[:, None]
        else:
            p_C = (det_v - np.asarray(cam.t_body_camera, float)) @ np.asarray(cam.R_body_camera, float)
            rows_v = (cam.K[1, 1] * p_C[:, 1] / p_C[:, 2] + cam.K[1, 2])[:, None]
        z = np.concatenate([m.rae for m in per_frame if m is not None])
        offsets = np.zeros((len(det_id), 1, 3))
    interpolation = rs.interpolation if mode == "batch" else config.fixed_lag.interpolation
    steps = SHUTTER_NEIGHBOURS[interpolation] if shutter else (0,)
    # the neighbour frames the motion over a row's delay is interpolated through (the fixed-lag
    # smoother adds a frame's detections once its last neighbour is in); one beyond the flight's
    # ends is frame k itself with h = 0: absent
    raw = det_frame[:, None] + np.asarray(steps)[None, :]
    nb = np.where((raw >= 0) & (raw < n), raw, det_frame[:, None])
    h_nb = t[nb] - t[det_frame][:, None]
    lm_rows = LandmarkRows(kind="corners" if model == "corners" else "rae", k=det_frame, n=nb,
                           h=h_nb, row_fraction=np.clip(rows_v, 0.0, H_img) / H_img,
                           omega_B=(omega_B[det_frame] if _rates_from_telemetry(rs.body_rate, tel) else None),
                           landmark_id=det_id,
                           p_landmark=np.array([lm_by_id[int(i)].position for i in det_id], float)
                           + (_start_offsets(start, det_id) if held else 0.0),
                           offsets_L=offsets, z=z, rolling_shutter=shutter,
                           yaw0=C.landmark_yaws(det_id, lm_by_id) + (_start_yaws(start, det_id) if held else 0.0),
                           points_own=corners_own)
    fs = FactorSet(var, track, att_rows, vel_rows, lm_rows, cam.R_body_camera, cam.t_body_camera, corner_lens, keys)

    # ---- motion factors
    motion: list[list] = [[] for _ in range(n)]
    white = mot.velocity_noise == "samples"
    _, w_w = N.interpolation_weights(t_tel, t + offset0)
    att_W = np.empty((n, 3, 3))
    vel_W = np.empty((max(n - 1, 0), 3, 3))
    for k in range(n):
        att_cov = N.attitude_prior_covariance(rpy[k], mot.attitude_sigma)
        if white:                                   # slerp of two noisy samples averages them
            att_cov = att_cov * float(np.sum(w_w[k] ** 2))
        att_noise = N.gaussian_model(att_cov)
        att_W[k] = att_noise.R()
        motion[k].append(fs.attitude_factor(k, att_noise))
    n_gap = 0
    gaps = telemetry_gaps(tel, mot.max_gap)
    for k in range(1, n):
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
        vel_W[k - 1] = np.diag(1.0 / np.asarray(sig, float))
        motion[k].append(fs.velocity_factor(k - 1, gtsam.noiseModel.Diagonal.Sigmas(sig)))

    # ---- landmark factors
    pixel_sigma = float(cam.pixel_sigma) if cam.pixel_sigma else meas_cfg.pixel_sigma
    dof = 2 * len(corners_own) if model == "corners" else 3
    cov_all = _landmark_covariances(model, cam, meas_cfg, init, det_frame, det_id, det_v, z, lm_by_id,
                                    corners_own, pixel_sigma)
    sqrt_info_all = (np.broadcast_to(np.eye(dof) / pixel_sigma, (len(det_id), dof, dof)) if cov_all is None
                     else np.swapaxes(np.linalg.cholesky(np.linalg.inv(cov_all)), 1, 2))
    gate_chi2 = {dof: chi2_ppf(config.robust.gate_probability, dof)}
    rb = config.robust
    k_eff = rb.k * np.sqrt(dof / 3.0)        # the same share of clean residuals below it at any dof
    corner_noise = gtsam.noiseModel.Isotropic.Sigma(dof, pixel_sigma) if cov_all is None else None
    landmarks: list[list[LandmarkFactor]] = [[] for _ in range(n)]
    for j in tqdm(range(len(det_id)), desc="build graph", unit="det", disable=not progress or None, leave=False):
        base = corner_noise if cov_all is None else N.gaussian_model(cov_all[j])
        fac = fs.landmark_factor(j, N.robust_model(base, rb.kernel, k_eff))
        k = int(det_frame[j])
        landmarks[k].append(LandmarkFactor(fac, k, int(det_rows[j]), int(det_id[j]), dof, j))

    repeated = _repeated_ids(det_frame, det_id)
    info = {
        "frames_total": int(len(frames_all)),
        "frames_estimated": int(n),
        "frames_outside_telemetry": int((~inside).sum()),
        "detections_outside_telemetry": int(dropped_det),
        "frames_with_landmarks": int((n_seen > 0).sum()),
        "detections": int(n_seen.sum()),
        "landmarks_seen": seen_ids,
        "unknown_id_detections": int(len(unknown_rows)),
        "reidentified_detections": int(relabelled.sum()),
        "reidentified_rows": sorted(int(r) for r in det_rows[relabelled]),
        "unknown_ids": unknown_ids,
        "repeated_id_detections": int(repeated),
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
        "calibration_enabled": bool(cal.enabled),
        "rolling_shutter_modelled": bool(shutter),
        "landmarks_refined": bool(refine),
        "build_s": time.perf_counter() - t_start,
        "o_la_held_sigma": held_ola,
    }
    if refine and post:
        # the priors' means as landmarks.yaml + the campaign's offsets: reported offsets stay from landmarks.yaml
        info["landmark_prior_offsets"] = {k: [float(x) for x in v] for k, v in prior_offsets.items()}
        info["landmark_prior_yaw_offsets"] = dict(prior_yaw_offsets)
    if post:
        info["priors_from"] = "campaign"
    if coarse is not None:
        info["time_offset_coarse"] = {"offset": coarse.offset, "attitude_cue": coarse.attitude_cue,
                                      "velocity_cue": coarse.velocity_cue, "frames": coarse.frames}
    return Problem(t=t, frame=frames, initial=values, priors=priors, motion=motion, landmarks=landmarks,
                   factors=fs, variables=var, init=init, gate_chi2=gate_chi2, constants=constants, pinned=pinned,
                   warnings=warnings, info=info, attitude_sqrt_info=att_W, velocity_sqrt_info=vel_W,
                   landmark_sqrt_info=sqrt_info_all, robust=(rb.kernel, float(k_eff)))


def _rpy(R_ned_frd):
    from fgloc.frames import matrix_to_euler_zyx
    roll, pitch, yaw = matrix_to_euler_zyx(R_ned_frd)
    return roll, pitch, yaw


def lens_prior_sigma(camera, configured) -> np.ndarray:
    """(8,) the lens prior's 1-sigma of :data:`fgloc.camera.INTRINSICS`: camera.yaml's
    ``intrinsics_sigma`` (the calibration's own, spec v3) when it has one, else the config's
    ``calibration.intrinsics.prior_sigma``.  A coefficient the calibration held (sigma 0, e.g.
    a fixed tangential term) keeps a thousandth of the configured sigma: held, not infinitely
    certain."""
    configured = np.asarray(configured, float)
    own = getattr(camera, "intrinsics_sigma", None)
    if own is None:
        return configured
    own = np.asarray(own, float).ravel()[:len(configured)]
    own = np.r_[own, configured[len(own):]]
    return np.maximum(own, 1e-3 * configured)


def _carried_sigmas(start: dict) -> dict[str, np.ndarray]:
    """name -> (k,) sigma of each constant an earlier run's calibration (summary.json) gives
    with a sigma; floored at a tiny positive value (a zero sigma is a constant held fixed).

    The misalignment is not carried: about the vertical it trades with O_LA, which only the
    velocity's direction separates, and within one window the pair wanders with the window's
    noise, far from the batch's estimate; both stay held at the earlier run's values."""
    out = {}
    for name in ("time_offset", "velocity_latency", "readout_time"):
        s = start.get(f"{name}_sigma")
        if s is not None:
            out[name] = np.maximum(np.atleast_1d(np.asarray(s, float)), 1e-12)
    s = start.get("intrinsics_sigma")
    if s and start.get("intrinsics"):
        out["intrinsics"] = np.maximum(np.array([float(s[k]) for k in camera_model.INTRINSICS]), 1e-12)
    return out


def _start_offsets(start: dict, det_id) -> np.ndarray:
    """Each detection's landmark offset (m, 3) from an earlier run's ``landmark_offsets``."""
    offs = start.get("landmark_offsets") or {}
    return np.array([offs.get(str(int(i)), (0.0, 0.0, 0.0)) for i in det_id], float).reshape(-1, 3)


def _start_yaws(start: dict, det_id) -> np.ndarray:
    """Each detection's landmark yaw offset (m,) from an earlier run's ``landmark_yaw_offsets``."""
    offs = start.get("landmark_yaw_offsets") or {}
    return np.array([offs.get(str(int(i)), 0.0) for i in det_id], float)


def _measurement_model(meas_cfg, flight) -> str:
    """``measurement.model``, with ``auto``: the corners when detections.csv has them."""
    if meas_cfg.model != "auto":
        return meas_cfg.model
    return "corners" if flight.detections.corners_px is not None else "propagated"


def _rates_from_telemetry(choice: str, tel) -> bool:
    """Whether the rolling shutter turns the pose with the telemetry's body rates (``p, q, r``)
    or with the neighbour poses' rotation (``poses``; ``auto``: the telemetry's when it has
    them - slerped 10 Hz attitudes are too noisy for it)."""
    return choice == "telemetry" or (choice == "auto" and tel.rates_frd is not None)


def _repeated_ids(det_frame, det_id) -> int:
    """Detections whose id appears more than once in their frame (spec v2 allows it)."""
    pairs = det_frame.astype(np.int64) * (1 << 20) + det_id.astype(np.int64)
    _, inv, counts = np.unique(pairs, return_inverse=True, return_counts=True)
    return int(np.sum(counts[inv] > 1))


def _landmark_covariances(model, cam, meas_cfg, init, det_frame, det_id, det_v, z, lm_by_id, corners_own,
                          pixel_sigma):
    """Per-detection RAE covariances (m, 3, 3), or None for the corners model (isotropic)."""
    from fgloc.frames import rot_z
    if model == "corners":
        return None
    if model == "thesis":
        noise = MeasurementNoise(meas_cfg.thesis.range_c, meas_cfg.thesis.azimuth_sigma,
                                 meas_cfg.thesis.elevation_sigma)
        return np.array([N.thesis_rae_covariance(zz, noise) for zz in z])                 # eq. 4.33-4.34
    R_bc = np.asarray(cam.R_body_camera, float)
    t_bc = np.asarray(cam.t_body_camera, float)
    yaw = C.landmark_yaws(det_id, lm_by_id)
    R_C_lm = np.swapaxes(R_bc, 0, 1) @ np.swapaxes(init.R_L_B[det_frame], 1, 2) @ rot_z(yaw)
    cov_C = N.pnp_translation_covariance_batch((det_v - t_bc) @ R_bc, R_C_lm, corners_own, cam.K, cam.dist,
                                               pixel_sigma, cam.distortion_model)
    J = rae_jacobian(det_v)
    return J @ (R_bc @ cov_C @ R_bc.T) @ np.swapaxes(J, 1, 2)


def _gap_overlap(gaps, a, b):
    """(seconds of [a, b] inside telemetry gaps, the first such gap (t0, t1) or None)."""
    hit = [(g0, g1) for g0, g1 in gaps if g1 > a and g0 < b]
    return sum(min(b, g1) - max(a, g0) for g0, g1 in hit), (hit[0] if hit else None)
