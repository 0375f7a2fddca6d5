"""The simulator: a complete flight (spec section 2) and its truth, deterministic per seed.

Clocks: the true (telemetry) clock runs from 0; frame k is captured at true time k / frame_rate
and stamped on the camera clock as ``k / frame_rate - time_offset`` (so that, as in
:mod:`fgloc.align`, a frame stamped ``t`` was taken at telemetry time ``t + time_offset``).
groundtruth.csv is stamped like frames.csv (camera clock), holding the true pose at capture.

A :class:`fgloc.sim.world.World` adds a real flight's error sources: the world's clock offset
(added to ``time_offset``; flight.yaml declares none), the velocity latency and attitude bias
of the telemetry, the true map, lens and mounting the corners are projected through (PnP uses
camera.yaml's nominal lens, as the real pipeline does), the rolling shutter (each corner at its
row's time, :mod:`fgloc.sim.rolling_shutter`), the body rates and the reference receiver's
groundtruth_rtk.csv.  The true constants go to :attr:`SimTruth.calibration` and truth.yaml.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from fgloc.atomic import write_text
from fgloc.flightdata import Camera, Detections, Flight, FlightMeta, Frames, GroundTruth, LandmarkMap
from fgloc.errors import ConfigError
from fgloc.frames import flu_to_frd, matrix_to_quat
from fgloc.sim.config import SimConfig
from fgloc.sim.layouts import make_layout, perturb_layout
from fgloc.sim.sensors import body_rates, measure_landmark, simulate_telemetry, telemetry_times, visible_sets
from fgloc.sim.trajectories import Path as FlightPath
from fgloc.sim.trajectories import make_path
from fgloc.sim.world import (World, attitude_error, draw_world, effective_misalignment, reference_noise, so3_exp,
                             world_streams)

N_CORNERS = 12
#: The reference receiver's view of the path, written beside the exact groundtruth.csv.
REFERENCE_FILE = "groundtruth_rtk.csv"


@dataclass(frozen=True)
class SimTruth:
    """What really happened in a simulated flight.

    o_la : the true landmark alignment angle, rad.  time_offset : the true camera-telemetry
    offset, s.  landmarks : the true map (positions perturbed when placement error is
    simulated; the flight's landmarks.yaml stays nominal).  t : (n,) frame stamps, camera
    clock; t_capture : (n,) capture times (row 0), telemetry clock.  p_L (n, 3), R_L_B (n, 3, 3),
    v_L (n, 3) : true body pose and velocity at each frame.  visible : per frame, the ids
    (k,) whose whole sheet was in view.  corners_px_true (m, 12, 2), p_C_true (m, 3): the
    noise-free corners (each at its row's time under a rolling shutter) and corner 0 in the
    true camera frame at the frame time, for each detection row.  path : the continuous path.
    calibration : the true constants (keys of :data:`CALIBRATION_KEYS`, the ``calibration:``
    mapping of truth.yaml).  camera : the true camera (lens, mounting, readout, exposure).
    reference : groundtruth_rtk.csv (an RTK receiver's noisy view of the path) or None.
    attitude_error : (k, 3) rotation vectors, rad, of the telemetry attitude error
    R_L_B_true^T R_L_B_reported at each telemetry row (bias plus drift), or None.  world :
    the :class:`fgloc.sim.world.World` simulated.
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
    calibration: dict = field(default_factory=dict)
    camera: Camera | None = None
    reference: GroundTruth | None = None
    attitude_error: np.ndarray | None = None
    world: World | None = None


#: The keys of truth.yaml's ``calibration:`` mapping (and of :attr:`SimTruth.calibration`).
CALIBRATION_KEYS = ("world", "time_offset", "velocity_latency", "camera_misalignment", "mount_error",
                    "attitude_bias", "readout_time", "pixel_sigma", "landmark_offsets")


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


def check_world(world: World, config: SimConfig, where: str | None = None) -> None:
    """A world's times against the simulated camera: the rolling-shutter readout and the
    exposure must fit in one frame interval.  ConfigError naming ``where`` (the world file)
    and the key."""
    where = where or f"world {world.name}"
    interval = 1.0 / config.frame_rate
    for key in ("readout_time", "exposure_time"):
        value = getattr(world, key)
        if value is not None and value > interval:
            raise ConfigError(f"{where}.{key}: {value!r} s is longer than the frame interval ({interval:g} s "
                              f"at frame_rate {config.frame_rate:g} Hz)")


@dataclass(frozen=True)
class SharedTruth:
    """What several simulated flights share (one site, one drone): the true landmark map
    (positions and yaws), the mount error (3,) rad and the true lens K_true (3, 3), dist_true.
    A flight simulated with one draws everything else (attitude bias, noise) from its seed."""

    landmarks: LandmarkMap
    mount_error: np.ndarray
    K_true: np.ndarray
    dist_true: np.ndarray


def shared_truth(result: "SimResult") -> SharedTruth:
    """The site and drone of a simulated flight, for more flights of them."""
    tr = result.truth
    return SharedTruth(landmarks=tr.landmarks, mount_error=np.asarray(tr.calibration["mount_error"], float),
                       K_true=np.asarray(tr.camera.K, float), dist_true=np.asarray(tr.camera.dist, float))


def simulate(config: SimConfig, seed: int = 0, world: World | None = None, progress: bool = False,
             path: FlightPath | None = None, shared: SharedTruth | None = None) -> SimResult:
    """Simulate one flight in ``world`` (None: the ideal world, today's simulator exactly).

    Random streams are independent children of ``np.random.default_rng(seed)``: the
    simulator's own three (placement, telemetry, pixels) and then one per world source
    (:data:`fgloc.sim.world.STREAMS`), so e.g. changing the pixel noise leaves the telemetry
    noise unchanged, and switching one world source off leaves the others' draws unchanged.
    The world's clock offset adds to ``config.time_offset``; its placement sigmas, when set,
    replace the layout's; its pixel sigma, when set, replaces ``detection.pixel_sigma``.
    ``path``: the flight path to fly instead of the configured trajectory's (e.g. a mission's,
    :func:`fgloc.sim.mission.mission_path`).
    ``shared``: the true map, mount and lens of an earlier flight of the same site and drone
    (:func:`shared_truth`) instead of this seed's draws of them.
    """
    world = World() if world is None else world
    check_world(world, config)
    root = np.random.default_rng(seed)
    rng_place, rng_tel, rng_pix = root.spawn(3)
    rngs = world_streams(root)
    if world.placement_sigma > 0 or world.placement_yaw_sigma > 0:
        config = config.replace(layout__placement_error_sigma=world.placement_sigma,
                                layout__placement_yaw_sigma=world.placement_yaw_sigma)
    cam_cfg, det_cfg = config.camera, config.detection
    pixel_sigma = det_cfg.pixel_sigma if world.pixel_sigma is None else world.pixel_sigma
    time_offset = config.time_offset + world.time_offset
    # camera.yaml pixel_sigma is optional and positive: a noise-free simulation omits it
    declared = pixel_sigma if world.declared_pixel_sigma is None else world.declared_pixel_sigma
    camera = replace(make_camera(cam_cfg), pixel_sigma=declared if declared > 0 else None,
                     readout_time=world.readout_time, exposure_time=world.exposure_time)
    draw = draw_world(world, camera.K, camera.dist, rngs, pixel_scale=cam_cfg.resolution_scale)
    if shared is not None:
        draw = replace(draw, mount_error=np.asarray(shared.mount_error, float),
                       K_true=np.asarray(shared.K_true, float), dist_true=np.asarray(shared.dist_true, float))
    camera_true = camera
    if np.any(draw.K_true != camera.K) or np.any(draw.dist_true != camera.dist) or np.any(draw.mount_error):
        camera_true = replace(camera, K=draw.K_true, dist=draw.dist_true,
                              R_body_camera=np.asarray(camera.R_body_camera, float) @ so3_exp(draw.mount_error))
    nominal = make_layout(config.layout)
    if config.layout.placement_error_sigma > 0 or config.layout.placement_yaw_sigma > 0:
        true_map = perturb_layout(nominal, config.layout.placement_error_sigma,
                                  config.layout.placement_yaw_sigma, rng_place)
    else:
        true_map = nominal
    if shared is not None:
        true_map = shared.landmarks
    path = make_path(config.trajectory, nominal) if path is None else path

    def pose_at(t):
        s = path.state(t)
        return s.R_L_B, s.p_L

    duration = path.duration if config.duration is None else config.duration
    n_frames = int(np.floor(duration * config.frame_rate + 1e-9)) + 1
    t_capture = np.arange(n_frames) / config.frame_rate
    t_stamp = t_capture - time_offset
    st = path.state(t_capture)

    in_view = visible_sets(camera_true, true_map, st.R_L_B, st.p_L, det_cfg.min_depth, det_cfg.border_px)
    rows_frame, rows_id, rows_p, rows_uv, rows_uv_true, rows_p_true, visible = [], [], [], [], [], [], []
    for k in tqdm(range(n_frames), desc="simulate", unit="frame", disable=not progress or None, leave=False):
        ids = in_view[k]
        seen = []
        for lid in ids:
            m = measure_landmark(camera, true_map, int(lid), st.R_L_B[k], st.p_L[k], pixel_sigma,
                                 rng_pix, det_cfg.pnp_method, camera_true=camera_true,
                                 pose_at=pose_at if world.readout_time > 0 else None, t_frame=float(t_capture[k]))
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
    # GPS velocity latency, apart from the attitude: v_reported(t) = v_true(t - latency)
    v_tel = st_tel.v_L if world.velocity_latency == 0 else path.state(t_tel - world.velocity_latency).v_L
    # autopilot attitude error: R_L_B_reported = R_L_B_true Exp(beta(t)) (FLU body)
    att_err = attitude_error(world, draw.attitude_bias, t_tel, rngs["attitude_drift"])
    R_tel = st_tel.R_L_B if not np.any(att_err) else st_tel.R_L_B @ so3_exp(att_err)
    telemetry = simulate_telemetry(t_tel, v_tel, R_tel, config.o_la, config.telemetry, rng_tel)
    if world.gyro_sigma is not None:
        # the gyro measures the true body's rates, FRD axes (spec section 2, telemetry.csv p, q, r)
        rates = flu_to_frd(body_rates(path, t_tel))
        rates = rates + rngs["gyro"].normal(size=rates.shape) * world.gyro_sigma
        telemetry = replace(telemetry, rates_frd=rates)

    frames = Frames(frame=np.arange(n_frames), t=t_stamp,
                    file=tuple(f"frame_{k:06d}.png" for k in range(n_frames)))
    groundtruth = GroundTruth(t=t_stamp, p_L=st.p_L, q_L_B=matrix_to_quat(st.R_L_B))
    reference = None
    if world.reference is not None:
        reference = GroundTruth(t=t_stamp, p_L=st.p_L + reference_noise(world.reference, t_capture, rngs["reference"]))
    notes = f"simulated by fgloc (seed {seed}, trajectory {path.kind}, layout {config.layout.kind})"
    if not world.is_ideal:
        notes = f"simulated by fgloc (seed {seed}, trajectory {path.kind}, layout {config.layout.kind}, world {world.name})"
    meta = FlightMeta(name=config.name, notes=notes)
    flight = Flight(root=Path("."), camera=camera, landmarks=nominal, telemetry=telemetry, frames=frames,
                    detections=detections, groundtruth=groundtruth, meta=meta)
    nominal_by_id = nominal.by_id()
    calibration = {
        "world": world.name,
        "time_offset": float(time_offset),
        "velocity_latency": float(world.velocity_latency),
        "camera_misalignment": [float(v) for v in effective_misalignment(
            camera.R_body_camera, draw.mount_error, draw.attitude_bias)],
        "mount_error": [float(v) for v in draw.mount_error],
        "attitude_bias": [float(v) for v in draw.attitude_bias],
        "readout_time": float(world.readout_time),
        "pixel_sigma": float(pixel_sigma),
        "landmark_offsets": {int(lm.id): [float(v) for v in np.asarray(lm.position, float)
                                          - np.asarray(nominal_by_id[lm.id].position, float)]
                             for lm in true_map.landmarks},
    }
    truth = SimTruth(
        o_la=float(config.o_la), time_offset=float(time_offset), landmarks=true_map,
        t=t_stamp, t_capture=t_capture, p_L=st.p_L, R_L_B=st.R_L_B, v_L=st.v_L, visible=tuple(visible),
        corners_px_true=np.asarray(rows_uv_true, float).reshape(m, N_CORNERS, 2),
        p_C_true=np.asarray(rows_p_true, float).reshape(m, 3), path=path, seed=int(seed),
        calibration=calibration, camera=camera_true, reference=reference,
        attitude_error=att_err, world=world)
    return SimResult(flight=flight, truth=truth, config=config)


def truth_mapping(result: SimResult) -> dict:
    """The content of truth.yaml: true o_la, time offset, seed, the true landmark map, the
    true constants (``calibration:``) and the true lens and mounting (``camera_true:``)."""
    tr = result.truth
    out = {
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
    if tr.calibration:
        out["calibration"] = {k: tr.calibration[k] for k in CALIBRATION_KEYS}
    if tr.camera is not None:
        cam = tr.camera
        out["camera_true"] = {"K": np.asarray(cam.K, float).tolist(),
                              "dist": [float(v) for v in np.ravel(cam.dist)],
                              "R_body_camera": np.asarray(cam.R_body_camera, float).tolist()}
    if tr.world is not None:
        out["world_settings"] = _plain(dataclasses.asdict(tr.world))
    return out


def _plain(value):
    """Tuples to lists, recursively (for yaml.safe_dump)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def write_simulation(result: SimResult, out_dir) -> Path:
    """Write the flight folder (spec section 2, via :func:`fgloc.flight.write_flight`) and
    ``truth.yaml`` beside it; returns the folder."""
    from fgloc.flight import write_flight, write_groundtruth
    out = Path(out_dir)
    write_flight(result.flight, out)
    if result.truth.reference is not None:
        write_groundtruth(result.truth.reference, out / REFERENCE_FILE)
    write_text(out / "truth.yaml", "# simulation truth (not part of the flight format)\n"
               + yaml.safe_dump(truth_mapping(result), sort_keys=False, default_flow_style=None))
    return out
