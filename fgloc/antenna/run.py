"""``fgloc source``: the source's pose at the receiver's samples from the batch smoother's
solution, run here or reused, into source.csv (spec section 6).

The solution is reused from ``FLIGHT/out/smoother-batch/`` when that run is current (its
summary.json's input fingerprint is the flight's as it is now, :mod:`fgloc.runs`) and holds
the consecutive poses' joint covariances (``pose_pairs.csv``, written beside the run's
outputs by the first ``fgloc source``); otherwise the batch smoother runs (its outputs
replace that folder as ``fgloc smooth`` writes them, plus ``pose_pairs.csv``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgloc.antenna.files import (ANTENNA_FILE, SAMPLES_FILE, SOURCE_FILE, Antenna, Samples, read_antenna,
                                 read_samples, write_source)
from fgloc.antenna.source import SourcePoses, bracket, source_poses
from fgloc.atomic import write_text
from fgloc.errors import FglocError
from fgloc.flight.csvio import _csv_text, _floats_cells, _read_csv
from fgloc.flight.textio import _err
from fgloc.trajectory import PosePairs

#: The batch smoother's output folder name under FLIGHT/out/ (fgloc.runs).
SMOOTHER_RUN = "smoother-batch"
PAIRS_FILE = "pose_pairs.csv"
#: m: the antenna measurement's requirement (thesis section 1.2: under 1 cm below 3 m at 400 MHz)
REQUIREMENT = 0.01
#: the position sigma's multiple held against :data:`REQUIREMENT` (2 sigma: 95 %)
REQUIREMENT_K = 2.0


def write_pose_pairs(pairs: PosePairs, t, path) -> Path:
    """pose_pairs.csv: per interval ``t_a, t_b``, the velocity factor's sigmas and the upper
    triangle ``c_i_j`` (i <= j) of the joint covariance (see :class:`PosePairs`)."""
    d = pairs.cov.shape[-1]
    iu = np.triu_indices(d)
    header = ["t_a", "t_b", "sigma_x", "sigma_y", "sigma_z"] + [f"c_{i}_{j}" for i, j in zip(*iu)]
    t = np.asarray(t, float)
    cols = [_floats_cells(t[:-1]), _floats_cells(t[1:])] + [_floats_cells(pairs.interval_sigma[:, i]) for i in range(3)]
    tri = pairs.cov[:, iu[0], iu[1]]
    cols += [_floats_cells(tri[:, m]) for m in range(tri.shape[1])]
    return write_text(path, _csv_text(header, cols))


def read_pose_pairs(path, t, misalignment) -> PosePairs:
    """pose_pairs.csv back (its intervals must be those of the frames ``t``)."""
    path = Path(path)
    tab = _read_csv(path, ("t_a", "t_b", "sigma_x", "sigma_y", "sigma_z"))
    names = [c for c in tab.columns if c.startswith("c_")]
    d = int(round((np.sqrt(8 * len(names) + 1) - 1) / 2))
    if d not in (12, 15) or d * (d + 1) // 2 != len(names):
        raise _err(path, f"expected the upper triangle of a 12x12 or 15x15 covariance, got {len(names)} columns",
                   tab.header_line)
    t = np.asarray(t, float)
    if len(tab) != len(t) - 1 or not np.allclose(tab.floats("t_a"), t[:-1], atol=1e-9):
        raise _err(path, "its intervals are not the frames of trajectory.csv beside it", tab.header_line)
    iu = np.triu_indices(d)
    cov = np.zeros((len(tab), d, d))
    for m, (i, j) in enumerate(zip(*iu)):
        cov[:, i, j] = cov[:, j, i] = tab.floats(f"c_{i}_{j}")
    sig = np.stack([tab.floats(c) for c in ("sigma_x", "sigma_y", "sigma_z")], axis=1)
    return PosePairs(cov=cov, interval_sigma=sig, misalignment=np.asarray(misalignment, float))


def _reuse(flight_dir: Path):
    """The current batch run with its pose pairs, or None."""
    from fgloc.runs import StaleOutput
    from fgloc.runs import _reuse as reuse_run
    run = flight_dir / "out" / SMOOTHER_RUN
    if not (run / PAIRS_FILE).is_file():
        return None
    try:
        tr = reuse_run(flight_dir, SMOOTHER_RUN)
    except StaleOutput:
        return None
    if tr is None:
        return None
    cal = dict(tr.info.get("calibration") or {})
    pairs = read_pose_pairs(run / PAIRS_FILE, tr.t, cal.get("camera_misalignment", np.zeros(3)))
    return dataclasses.replace(tr, pose_pairs=pairs)


@dataclass(frozen=True)
class SourceRun:
    """What :func:`run_source` did: the poses, the file written, whether the smoother ran."""

    poses: SourcePoses
    out: Path
    solution: str                       # "run" or the folder reused
    trajectory: object
    samples: Samples
    antenna: Antenna

    def summary(self) -> dict:
        v = self.poses.values
        pos = np.sqrt(v["sigma_x"] ** 2 + v["sigma_y"] ** 2 + v["sigma_z"] ** 2)
        return {"samples": int(len(self.poses)), "in_view": int(np.sum(self.poses.in_view)),
                "solution": self.solution, "out": str(self.out),
                "position_sigma_median": float(np.median(pos)),
                "share_within_requirement": float(np.mean(REQUIREMENT_K * pos <= REQUIREMENT)),
                "requirement_m": REQUIREMENT, "requirement_k": REQUIREMENT_K}


def position_sigma(values) -> np.ndarray:
    """The 3-D position sigma (n,) of source.csv's rows: ``sqrt(sigma_x^2 + sigma_y^2 + sigma_z^2)``."""
    return np.sqrt(np.asarray(values["sigma_x"]) ** 2 + np.asarray(values["sigma_y"]) ** 2
                   + np.asarray(values["sigma_z"]) ** 2)


def run_source(flight_dir, samples_path=None, out=None, antenna_path=None, config=None, progress: bool = True,
               rerun: bool = False, echo=lambda s: None) -> SourceRun:
    """``fgloc source`` (see the module doc): reads antenna.yaml and samples.csv (default in
    the flight folder), checks the samples lie inside the flight's frames, gets the solution,
    writes source.csv (default ``FLIGHT/out/source.csv``) atomically.  Returns a
    :class:`SourceRun`."""
    from fgloc.flight import read_flight
    from fgloc.graph import load_smoother_config, smooth
    from fgloc.runs import run_on_flight

    root = Path(flight_dir)
    flight = read_flight(root, detections=False)
    a_path = Path(antenna_path) if antenna_path is not None else root / ANTENNA_FILE
    s_path = Path(samples_path) if samples_path is not None else root / SAMPLES_FILE
    for p, what in ((a_path, "the antenna under test and the source"), (s_path, "the receiver's sample times")):
        if not p.is_file():
            raise FglocError(f"{p}: not found (spec section 6: {what})")
    antenna = read_antenna(a_path)
    samples = read_samples(s_path, flight.meta.time_origin_unix)
    out = Path(out) if out is not None else root / "out" / SOURCE_FILE
    if flight.frames is not None and len(flight.frames.t) >= 2:       # before a long solve
        bracket(flight.frames.t, samples.t, str(s_path), samples.lines)
    traj = None if rerun else _reuse(root)
    solution = str(root / "out" / SMOOTHER_RUN)
    if traj is None:
        cfg = load_smoother_config(config)
        echo(f"source: running the batch smoother on {root} ...")
        done = run_on_flight(root, lambda f: smooth(f, cfg, mode="batch", progress=progress, pose_pairs=True),
                             out_dir=root / "out" / SMOOTHER_RUN, progress=progress, plots=False)
        traj = done.trajectory
        write_pose_pairs(traj.pose_pairs, traj.t, done.out_dir / PAIRS_FILE)
        flight = done.flight
        solution = "run"
    else:
        echo(f"source: reusing {solution}/")
    cfg = load_smoother_config(config)
    poses = source_poses(traj, flight.telemetry, flight.camera, antenna, samples.t, samples.lines, str(s_path),
                         attitude_sigma=cfg.motion.attitude_sigma)
    try:
        write_source(out, samples.t, poses.values, poses.in_view, samples.columns)
    except ValueError as exc:
        raise FglocError(f"{s_path}: {exc}") from None
    return SourceRun(poses=poses, out=out, solution=solution, trajectory=traj, samples=samples, antenna=antenna)
