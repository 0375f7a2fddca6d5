"""The simulator: a complete flight (spec section 2) and its truth, deterministic per seed.

Clocks: the true (telemetry) clock runs from 0; frame k is captured at true time k / frame_rate
and stamped on the camera clock as ``k / frame_rate - time_offset`` (so that, as in
:mod:`fgloc.align`, a frame stamped ``t`` was taken at telemetry time ``t + time_offset``).
groundtruth.csv is stamped like frames.csv (camera clock), holding the true pose at capture.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from fgloc.atomic import write_text
from fgloc.flight import Camera, Detections, Flight, FlightMeta, Frames, GroundTruth, LandmarkMap
from fgloc.frames import matrix_to_quat
from fgloc.sim.config import SimConfig
from fgloc.sim.layouts import make_layout, perturb_layout
from fgloc.sim.sensors import measure_landmark, simulate_telemetry, telemetry_times, visible_sets
from fgloc.sim.trajectories import Path as FlightPath
from fgloc.sim.trajectories import make_path

N_CORNERS = 12


@dataclass(frozen=True)
class SimTruth:
    """What really happened in a simulated flight.

    o_la : the true landmark alignment angle, rad.  time_offset : the true camera-telemetry
    offset, s.  landmarks : the true map (positions perturbed when placement error is
    simulated; the flight's landmarks.yaml stays nominal).  t : (n,) frame stamps, camera
    clock; t_capture : (n,) capture times, telemetry clock.  p_L (n, 3), R_L_B (n, 3, 3),
    v_L (n, 3) : true body pose and velocity at each frame.  visible : per frame, the ids
    (k,) whose whole sheet was in view.  corners_px_true (m, 12, 2), p_C_true (m, 3): the
    noise-free corners and corner 0 in C for each detection row.  path : the continuous path.
    """

    o_la: float
    time_offset: float
    landmarks: LandmarkMap
    t: np.ndarray
    t_capture: np.ndarray
    p_L: np.ndarray
    R_L_B: np.ndarray
    v_L: np.ndarray
    visible: tuple[np.ndarray, ...]
    corners_px_true: np.ndarray
    p_C_true: np.ndarray
    path: FlightPath
    seed: int = 0


@dataclass(frozen=True)
class SimResult:
    """``flight`` (a :class:`fgloc.flight.Flight` as a reader would return it), ``truth``
    (:class:`SimTruth`) and the ``config`` it came from."""

    flight: Flight
    truth: SimTruth
    config: SimConfig


def make_camera(cfg) -> Camera:
    """The :class:`fgloc.flight.Camera` of a :class:`fgloc.sim.config.CameraConfig`."""
    return Camera(image_size=cfg.size_px, K=cfg.K, dist=np.asarray(cfg.dist, float),
                  R_body_camera=np.asarray(cfg.R_body_camera, float),
                  t_body_camera=np.asarray(cfg.t_body_camera, float), distortion_model=cfg.distortion_model)


def simulate(config: SimConfig, seed: int = 0, progress: bool = False) -> SimResult:
    """Simulate one flight.

    Random streams are independent children of ``np.random.default_rng(seed)`` (placement,
    telemetry, pixels), so e.g. changing the pixel noise leaves the telemetry noise unchanged.
    """
    root = np.random.default_rng(seed)
    rng_place, rng_tel, rng_pix = root.spawn(3)
    cam_cfg, det_cfg = config.camera, config.detection
    # camera.yaml pixel_sigma is optional and positive: a noise-free simulation omits it
    camera = replace(make_camera(cam_cfg), pixel_sigma=det_cfg.pixel_sigma if det_cfg.pixel_sigma > 0 else None)
    nominal = make_layout(config.layout)
    if config.layout.placement_error_sigma > 0 or config.layout.placement_yaw_sigma > 0:
        true_map = perturb_layout(nominal, config.layout.placement_error_sigma,
                                  config.layout.placement_yaw_sigma, rng_place)
    else:
        true_map = nominal
    path = make_path(config.trajectory, nominal)

    duration = path.duration if config.duration is None else config.duration
    n_frames = int(np.floor(duration * config.frame_rate + 1e-9)) + 1
    t_capture = np.arange(n_frames) / config.frame_rate
    t_stamp = t_capture - config.time_offset
    st = path.state(t_capture)

    in_view = visible_sets(camera, true_map, st.R_L_B, st.p_L, det_cfg.min_depth, det_cfg.border_px)
    rows_frame, rows_id, rows_p, rows_uv, rows_uv_true, rows_p_true, visible = [], [], [], [], [], [], []
    for k in tqdm(range(n_frames), desc="simulate", unit="frame", disable=not progress or None, leave=False):
        ids = in_view[k]
        seen = []
        for lid in ids:
            m = measure_landmark(camera, true_map, int(lid), st.R_L_B[k], st.p_L[k], det_cfg.pixel_sigma,
                                 rng_pix, det_cfg.pnp_method)
            if m is None:
                continue
            seen.append(int(lid))
            rows_frame.append(k)
            rows_id.append(m.landmark_id)
            rows_p.append(m.p_C)
            rows_uv.append(m.corners_px)
            rows_uv_true.append(m.corners_px_true)
            rows_p_true.append(m.p_C_true)
        visible.append(np.asarray(seen, int))

    m = len(rows_frame)
    rows_frame = np.asarray(rows_frame, int)
    detections = Detections(
        frame=rows_frame, t=t_stamp[rows_frame] if m else np.zeros(0),
        landmark_id=np.asarray(rows_id, int),
        p_C=np.asarray(rows_p, float).reshape(m, 3),
        corners_px=np.asarray(rows_uv, float).reshape(m, N_CORNERS, 2))

    t_tel = telemetry_times(t_capture[0], t_capture[-1], config.telemetry.rate, config.telemetry.start_offset)
    st_tel = path.state(t_tel)
    telemetry = simulate_telemetry(t_tel, st_tel.v_L, st_tel.R_L_B, config.o_la, config.telemetry, rng_tel)

    frames = Frames(frame=np.arange(n_frames), t=t_stamp,
                    file=tuple(f"frame_{k:06d}.png" for k in range(n_frames)))
    groundtruth = GroundTruth(t=t_stamp, p_L=st.p_L, q_L_B=matrix_to_quat(st.R_L_B))
    meta = FlightMeta(name=config.name,
                      notes=f"simulated by fgloc (seed {seed}, trajectory {path.kind}, layout {config.layout.kind})")
    flight = Flight(root=Path("."), camera=camera, landmarks=nominal, telemetry=telemetry, frames=frames,
                    detections=detections, groundtruth=groundtruth, meta=meta)
    truth = SimTruth(
        o_la=float(config.o_la), time_offset=float(config.time_offset), landmarks=true_map,
        t=t_stamp, t_capture=t_capture, p_L=st.p_L, R_L_B=st.R_L_B, v_L=st.v_L, visible=tuple(visible),
        corners_px_true=np.asarray(rows_uv_true, float).reshape(m, N_CORNERS, 2),
        p_C_true=np.asarray(rows_p_true, float).reshape(m, 3), path=path, seed=int(seed))
    return SimResult(flight=flight, truth=truth, config=config)


def truth_mapping(result: SimResult) -> dict:
    """The content of truth.yaml: true o_la, time offset, seed, and the true landmark map."""
    tr = result.truth
    return {
        "o_la": tr.o_la,
        "time_offset": tr.time_offset,
        "seed": tr.seed,
        "frames": int(len(tr.t)),
        "frames_with_landmarks": int(sum(len(v) > 0 for v in tr.visible)),
        "detections": int(len(result.flight.detections.frame)),
        "trajectory": tr.path.kind,
        "landmarks_true": [{"id": int(lm.id), "position": [float(v) for v in lm.position], "yaw": float(lm.yaw)}
                           for lm in tr.landmarks.landmarks],
    }


def write_simulation(result: SimResult, out_dir) -> Path:
    """Write the flight folder (spec section 2, via :func:`fgloc.flight.write_flight`) and
    ``truth.yaml`` beside it; returns the folder."""
    from fgloc.flight import write_flight
    out = Path(out_dir)
    write_flight(result.flight, out)
    write_text(out / "truth.yaml", "# simulation truth (not part of the flight format)\n"
               + yaml.safe_dump(truth_mapping(result), sort_keys=False, default_flow_style=None))
    return out
