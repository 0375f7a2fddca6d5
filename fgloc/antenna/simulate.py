"""Closing the loop in the simulator: a mission (QGC WPL) flown over a site
(landmarks.yaml with ``origin_lla`` and ``o_la``) in any world, with the antenna measurement
around it: antenna.yaml, the receiver's samples.csv (50 Hz on its own UTC clock, ``t_unix``;
flight.yaml ``time_origin_unix``) and the true source at every sample (``source_truth.csv``,
truth only: no estimator reads it).  Outside the ideal world the true AUT origin and lever
arm differ from antenna.yaml's by draws of its declared sigmas."""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fgloc.antenna import geometry as G
from fgloc.antenna.files import Antenna, write_antenna, write_samples
from fgloc.antenna.mission import read_mission, site_origin
from fgloc.atomic import write_text
from fgloc.flight.csvio import _csv_text, _floats_cells

TRUTH_FILE = "source_truth.csv"
TRUTH_COLUMNS = ("t_unix", "t", "x", "y", "z", "r", "theta", "phi", "psi", "x_L", "y_L", "z_L")
#: Hz, the simulated receiver
SAMPLE_RATE = 50.0
#: UTC seconds of the simulated flights' camera time 0 (plus 1000 s per seed)
UTC_EPOCH = 1_750_000_000.0


def default_antenna(landmarks) -> Antenna:
    """An AUT at the layout's centre on the ground, a dipole along the body's y axis 30 cm below."""
    pos = np.array([lm.position for lm in landmarks.landmarks], float)
    c = 0.5 * (pos.min(axis=0) + pos.max(axis=0))
    return Antenna(aut_origin=np.array([c[0], c[1], 0.0]), aut_yaw=0.0, aut_origin_sigma=0.002,
                   lever_arm=np.array([0.0, 0.0, -0.30]), lever_arm_sigma=0.002, axis=np.array([0.0, 1.0, 0.0]))


def true_source(truth, antenna: Antenna, t_camera) -> np.ndarray:
    """(n, 10): x, y, z, r, theta, phi, psi in the AUT frame and the phase centre in L of the
    true source at camera times (the true airframe: the simulator's path at the true time)."""
    st = truth.path.state(np.asarray(t_camera, float) + truth.time_offset)
    s, a, _ = G.source_in_L(st.p_L, st.R_L_B, np.eye(3), np.eye(3), np.zeros(3), antenna.lever_arm, antenna.axis)
    d, aA, _ = G.to_aut(s, a, antenna.aut_origin, antenna.aut_yaw)
    y, _ = G.antenna_coordinates(d, aA)
    return np.column_stack([y, s])


@dataclass(frozen=True)
class MissionSimulation:
    result: object                      # fgloc.sim.SimResult
    antenna: Antenna
    t_unix: np.ndarray                  # the receiver's samples, UTC
    time_origin_unix: float
    truth: np.ndarray                   # (n, 10) see true_source
    true_antenna: Antenna | None = None  # the antenna as it really was (the declared one off by its sigmas)


def simulate_mission(mission_file, landmarks_file, config, seed: int = 0, world=None, antenna: Antenna | None = None,
                     heading: str = "hold", sample_rate: float = SAMPLE_RATE, progress: bool = False,
                     mission_speed: float = 1.0) -> MissionSimulation:
    """Fly the mission over the site of ``landmarks_file`` (see the module doc)."""
    from fgloc.flight import read_landmarks
    from fgloc.sim import simulate
    from fgloc.sim.mission import mission_path

    lmap = read_landmarks(landmarks_file)
    origin, o_la = site_origin(lmap, str(landmarks_file))
    mission = read_mission(mission_file, origin, o_la, default_speed=mission_speed)
    cfg = config.replace(o_la=o_la, duration=None, layout__kind="file", layout__path=str(landmarks_file))
    path = mission_path(mission, heading)
    res = simulate(cfg, seed=seed, world=world, progress=progress, path=path)
    ant = antenna if antenna is not None else default_antenna(lmap)
    origin_unix = UTC_EPOCH + 1000.0 * int(seed)
    t = res.truth.t
    rng = np.random.default_rng([int(seed), 2])
    true_ant = ant
    if world is not None and not world.is_ideal:
        # a real measurement's survey and lever arm are off by their declared sigmas
        true_ant = replace(ant, aut_origin=ant.aut_origin + rng.normal(size=3) * ant.aut_origin_sigma,
                           lever_arm=ant.lever_arm + rng.normal(size=3) * ant.lever_arm_sigma)
    phase = rng.uniform(0.0, 1.0 / sample_rate)
    t_unix = origin_unix + np.arange(t[0] + phase, t[-1], 1.0 / sample_rate)
    flight = replace(res.flight, meta=replace(res.flight.meta, time_origin_unix=origin_unix))
    res = replace(res, flight=flight)
    return MissionSimulation(result=res, antenna=ant, t_unix=t_unix, time_origin_unix=origin_unix,
                             truth=true_source(res.truth, true_ant, t_unix - origin_unix), true_antenna=true_ant)


def write_mission_simulation(sim: MissionSimulation, out) -> Path:
    """The flight folder (:func:`fgloc.sim.write_simulation`) plus antenna.yaml, samples.csv and
    source_truth.csv."""
    from fgloc.sim import write_simulation
    out = write_simulation(sim.result, out)
    write_antenna(sim.antenna, out / "antenna.yaml")
    write_samples(sim.t_unix, out / "samples.csv", {"sample": [str(i) for i in range(len(sim.t_unix))]}, unix=True)
    t = sim.t_unix - sim.time_origin_unix
    cols = [_floats_cells(sim.t_unix), _floats_cells(t)] + [_floats_cells(sim.truth[:, i]) for i in range(10)]
    write_text(out / TRUTH_FILE, _csv_text(TRUTH_COLUMNS, cols))
    return out
