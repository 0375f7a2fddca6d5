"""The Python API: the pipeline's steps as plain functions for scripts and notebooks.

Every function is quiet unless asked (``progress=True`` shows the tqdm bars the commands
show) and takes either a :class:`~fgloc.flight.Flight` or the path of a flight folder.
``import fgloc`` stays light: these names are imported on first use
(``fgloc.__getattr__``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def read_flight(path):
    """Read a flight folder (spec section 2) into a :class:`~fgloc.flight.Flight`."""
    from fgloc.flight import read_flight as _read
    return _read(path)


def _flight(flight_or_path):
    from fgloc.flight import Flight
    return flight_or_path if isinstance(flight_or_path, Flight) else read_flight(flight_or_path)


def detect(flight_or_path, progress: bool = False, force: bool = False, workers: int | None = 1):
    """Detect the landmarks in the flight's images/ (writes detections.csv, cached) and
    return the flight with its detections (a path is read once, images left to the detector)."""
    from dataclasses import replace

    from fgloc.flight import Flight
    from fgloc.flight import read_flight as _read
    from fgloc.vision.pipeline import detect_flight

    flight = flight_or_path if isinstance(flight_or_path, Flight) else _read(flight_or_path, detections=False)
    report = detect_flight(flight, progress=progress, force=force, workers=workers)
    return replace(flight, detections=report.detected)


def smooth(flight_or_path, config=None, mode: str = "batch", lag: float | None = None, progress: bool = False):
    """The factor-graph smoother (``mode`` "batch" or "fixed-lag") -> Trajectory."""
    from fgloc.graph import smooth as _smooth
    return _smooth(_flight(flight_or_path), config, mode=mode, lag=lag, progress=progress)


def source(flight_or_path, samples=None, antenna=None, trajectory=None, config=None, progress: bool = False):
    """The test source's pose at the receiver's sample times (spec section 6) ->
    :class:`fgloc.antenna.source.SourcePoses` (``values`` by source.csv column, ``in_view``,
    ``cov``).  ``samples``: sample times on the camera clock (an array) or a samples.csv path
    (default the flight's); ``antenna``: an :class:`~fgloc.antenna.files.Antenna` or an
    antenna.yaml path (default the flight's); ``trajectory``: a batch smoother solution with
    ``pose_pairs`` (default: the smoother runs, ``pose_pairs=True``)."""
    from fgloc.antenna.files import Antenna, read_antenna, read_samples
    from fgloc.antenna.source import source_poses
    from fgloc.graph import load_smoother_config
    from fgloc.graph import smooth as _smooth

    flight = _flight(flight_or_path)
    root = Path(flight.root)
    ant = antenna if isinstance(antenna, Antenna) else read_antenna(antenna if antenna is not None
                                                                    else root / "antenna.yaml")
    lines, where = None, "samples"
    if samples is None or isinstance(samples, (str, Path)):
        s = read_samples(samples if samples is not None else root / "samples.csv", flight.meta.time_origin_unix)
        ts, lines, where = s.t, s.lines, s.path
    else:
        ts = np.asarray(samples, float)
    cfg = config if config is not None else load_smoother_config()
    traj = trajectory if trajectory is not None else _smooth(flight, cfg, progress=progress, pose_pairs=True)
    return source_poses(traj, flight.telemetry, flight.camera, ant, ts, lines, where,
                        attitude_sigma=cfg.motion.attitude_sigma)


def run_ukf(flight_or_path, config=None, progress: bool = False):
    """The thesis UKF (config: a UkfConfig or None for the bundled one) -> Trajectory."""
    from ukf_baseline import load_ukf_config
    from ukf_baseline import run_ukf as _run
    return _run(_flight(flight_or_path), config if config is not None else load_ukf_config(), progress=progress)


def simulate(config=None, seed: int = 0, progress: bool = False, **overrides):
    """Simulate a flight: ``config`` a SimConfig, a YAML path or None (the thesis flight);
    ``overrides`` replace config fields (``duration=20.0``, ``detection__pixel_sigma=0.5``).
    Returns the SimResult (``.flight``, ``.truth``)."""
    from fgloc.sim import SimConfig, load_sim_config
    from fgloc.sim import simulate as _simulate

    cfg = config if isinstance(config, SimConfig) else load_sim_config(config)
    if overrides:
        cfg = cfg.replace(**overrides)
    return _simulate(cfg, seed=seed, progress=progress)


def write_simulation(result, out_dir) -> Path:
    """Write a simulated flight's folder (with groundtruth.csv) and return its path."""
    from fgloc.sim import write_simulation as _write
    return _write(result, out_dir)


def evaluate(trajectory, reference, align: str = "none", max_dt: float = 0.01):
    """Compare a Trajectory with a reference: a Flight (its groundtruth.csv), a flight
    folder, a SimResult (its truth) or a GroundTruth.  Returns a TrajectoryEvaluation
    (``.summary`` holds RMSE, APE, per-axis errors, NEES)."""
    from fgloc.evaluation.metrics import evaluate_trajectory
    from fgloc.flight import Flight, GroundTruth
    from fgloc.frames import quat_to_matrix

    if isinstance(reference, (str, Path)):
        reference = read_flight(reference)
    if isinstance(reference, Flight):
        if reference.groundtruth is None:
            from fgloc.errors import FglocError
            raise FglocError(f"{reference.root}: no groundtruth.csv to evaluate against")
        reference = reference.groundtruth
    if isinstance(reference, GroundTruth):
        R = None if reference.q_L_B is None else quat_to_matrix(reference.q_L_B)
        return evaluate_trajectory(trajectory, reference.t, reference.p_L, R, max_dt=max_dt, align=align)
    truth = getattr(reference, "truth", reference)
    return evaluate_trajectory(trajectory, np.asarray(truth.t, float), truth.p_L, truth.R_L_B, max_dt=max_dt,
                               align=align)
