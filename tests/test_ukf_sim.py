"""The thesis UKF on the project's simulator (`fgloc.sim`): convergence on a
noise-free flight and 3-sigma consistency on the noisy thesis flight, against the
simulator's ground truth."""
import dataclasses as dc

import numpy as np
import pytest

from fgloc.evaluation.table import accuracy
from fgloc.frames import matrix_to_euler_zyx, wrap_angle
from fgloc.sim import load_sim_config, simulate
from ukf_baseline import load_ukf_config, run_ukf


@pytest.fixture(scope="module")
def configs():
    return load_sim_config(), load_ukf_config()


def test_noise_free_flight_converges_within_1mm(configs):
    sim_cfg, ukf_cfg = configs
    quiet = dc.replace(sim_cfg, detection=dc.replace(sim_cfg.detection, pixel_sigma=0.0),
                       telemetry=dc.replace(sim_cfg.telemetry, velocity_sigma=(0.0, 0.0, 0.0),
                                            attitude_sigma=(0.0, 0.0, 0.0)))
    res = simulate(quiet, seed=0)
    traj = run_ukf(res.flight, ukf_cfg, progress=False)       # the filter still assumes the thesis noise
    assert np.array_equal(traj.t, res.flight.frames.t)
    three = traj.landmarks_in_view >= 3
    assert three.sum() >= 40
    err = traj.p_L - res.truth.p_L
    assert np.abs(err[three]).max() <= 1e-3
    assert abs(traj.o_la - res.truth.o_la) < 2e-4
    r, p, y = matrix_to_euler_zyx(np.einsum("nji,njk->nik", res.truth.R_L_B, traj.R_L_B))
    assert np.abs(np.stack([r, p, y], -1)[three]).max() < 1e-3       # rad


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noisy_thesis_flight_truth_inside_3_sigma(configs, seed):
    sim_cfg, ukf_cfg = configs
    res = simulate(sim_cfg, seed=seed)
    traj = run_ukf(res.flight, ukf_cfg, progress=False)
    err = traj.p_L - res.truth.p_L
    inside = np.abs(err) <= 3.0 * traj.position_sigma
    assert inside.mean(axis=0).min() >= 0.97, inside.mean(axis=0)
    assert abs(wrap_angle(traj.o_la - res.truth.o_la)) <= 3.0 * traj.o_la_sigma
    # the Table 6.2 figures agree with errors computed here, and are centimetre-level or better
    a = accuracy(traj, res.flight.groundtruth)
    vis = traj.landmarks_in_view > 0
    assert a["x_cm"] == pytest.approx(100 * np.abs(err[vis, 0]).mean(), rel=1e-9)
    assert max(a["x_cm"], a["y_cm"], a["z_cm"]) < 2.0
    assert max(a["yaw_deg"], a["pitch_deg"], a["roll_deg"]) < 0.25
