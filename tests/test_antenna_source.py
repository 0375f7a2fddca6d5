"""fgloc source on a simulated flight: the source's pose at 50 Hz samples against the
simulator's truth (within its sigma), the CLI and the API agreeing, a run reused, and bad
samples one line naming file and line with nothing written."""
from __future__ import annotations

import numpy as np
import pytest

import fgloc
from fgloc.antenna import geometry as G
from fgloc.antenna.files import Antenna, read_source, write_antenna, write_samples
from fgloc.cli import main

ANT = Antenna(aut_origin=np.array([0.5, 3.5, 0.3]), aut_yaw=0.3, aut_origin_sigma=0.0,
              lever_arm=np.array([0.02, 0.0, -0.3]), lever_arm_sigma=0.0, axis=np.array([0.0, 1.0, 0.0]))
COLS = ("x", "y", "z", "r", "theta", "phi", "psi")


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    root = tmp_path_factory.mktemp("antenna_flight")
    res = fgloc.simulate(seed=3, duration=14.0)
    fgloc.write_simulation(res, root)
    write_antenna(ANT, root / "antenna.yaml")
    t = res.truth.t
    ts = np.arange(t[0] + 0.013, t[-1], 0.02)
    write_samples(ts, root / "samples.csv", {"power": -40.0 + np.sin(ts)})
    return root, res, ts


def truth_at(res, ts, antenna=ANT):
    st = res.truth.path.state(ts + res.truth.time_offset)
    s, a, _ = G.source_in_L(st.p_L, st.R_L_B, np.eye(3), np.eye(3), np.zeros(3), antenna.lever_arm, antenna.axis)
    d, aA, _ = G.to_aut(s, a, antenna.aut_origin, antenna.aut_yaw)
    return G.antenna_coordinates(d, aA)[0]


def errors(values, truth):
    e = np.column_stack([values[c] for c in COLS]) - truth
    e[:, 5] = (e[:, 5] + np.pi) % (2 * np.pi) - np.pi
    e[:, 6] = (e[:, 6] + np.pi / 2) % np.pi - np.pi / 2
    return e


def test_cli_source_against_the_simulators_truth_and_reuse(sim, capsys):
    root, res, ts = sim
    assert main(["source", str(root), "--no-progress"]) == 0
    out = capsys.readouterr()
    assert "within 1 cm at 2 sigma" in out.out and "running the batch smoother" in out.err
    src = read_source(root / "out" / "source.csv")
    assert np.allclose(src["t"], ts)
    text = (root / "out" / "source.csv").read_text().splitlines()
    assert text[0].endswith(",in_view,power")
    truth = truth_at(res, ts)
    e = errors(src, truth)
    sig = np.column_stack([src["sigma_" + c] for c in COLS])
    m = src["in_view"] == 1
    assert m.mean() > 0.3
    assert np.all(np.abs(e[m, :3]).mean(axis=0) < 0.005)                  # mm-level between and at frames
    z = np.abs(e[m]) / sig[m]
    assert np.mean(z < 3, axis=0).min() > 0.95, np.mean(z < 3, axis=0)   # inside 3 sigma
    assert np.all(sig[~m, :3].mean(axis=0) > sig[m, :3].mean(axis=0))   # dead reckoning: larger sigma
    # a second call reuses the run (its pose pairs), with the same result
    assert main(["source", str(root), "--no-progress", "--out", str(root / "again.csv")]) == 0
    assert "reusing" in capsys.readouterr().err
    again = read_source(root / "again.csv")
    for c in COLS:
        assert np.allclose(again[c], src[c], atol=1e-9, rtol=0)
        assert np.allclose(again["sigma_" + c], src["sigma_" + c], rtol=1e-6)


def test_api_source_matches_and_an_omitted_lever_arm_shows(sim):
    root, res, ts = sim
    flight = fgloc.read_flight(root)
    poses = fgloc.source(flight, samples=ts[::10])
    truth = truth_at(res, ts[::10])
    e = errors(poses.values, truth)
    assert np.abs(e[poses.in_view, :3]).mean() < 0.005
    wrong = Antenna(aut_origin=ANT.aut_origin, aut_yaw=ANT.aut_yaw, lever_arm=np.zeros(3), axis=ANT.axis)
    poses0 = fgloc.source(flight, samples=ts[::10], antenna=wrong)
    e0 = errors(poses0.values, truth)
    assert np.abs(e0[poses0.in_view, 2]).mean() > 0.25                     # the 0.3 m lever arm, left out


@pytest.mark.parametrize("rows,match", [
    ("t\n0.5\n1.0\n99.0\n", r"samples.csv: line 4: t = 99.0 s is outside the flight"),
    ("t\n1.0\nnan\n", r"samples.csv: line 3, column 't'"),
    ("t\n1.0\n1.0\n", r"samples.csv: line 3.*strictly increasing"),
])
def test_bad_samples_one_line_nothing_written(sim, tmp_path, capsys, rows, match):
    import re
    root, _, _ = sim
    bad = tmp_path / "samples.csv"
    bad.write_text(rows)
    out = tmp_path / "source.csv"
    assert main(["source", str(root), "--samples", str(bad), "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(match, err[0]), err
    assert not out.exists()


def test_pose_pairs_agree_with_the_marginals_of_each_frame(sim):
    root, _, _ = sim
    from fgloc.graph import load_smoother_config, smooth
    traj = smooth(fgloc.read_flight(root), load_smoother_config(), progress=False, pose_pairs=True)
    pp = traj.pose_pairs
    assert pp.cov.shape == (len(traj) - 1, 15, 15) and pp.with_misalignment
    R = traj.R_L_B
    for k in (0, len(traj) // 2, len(traj) - 2):
        for j, blk in ((k, slice(3, 6)), (k + 1, slice(9, 12))):
            assert np.allclose(R[j] @ pp.cov[k][blk, blk] @ R[j].T, traj.position_cov[j], rtol=1e-6, atol=1e-12)
        assert np.allclose(pp.cov[k], pp.cov[k].T) and np.all(np.linalg.eigvalsh(pp.cov[k]) > 0)
    # the consecutive poses are correlated (a joint, not two marginals side by side)
    c = pp.cov[len(traj) // 2]
    corr = c[3:6, 9:12] / np.sqrt(np.outer(np.diag(c)[3:6], np.diag(c)[9:12]))
    assert np.max(np.abs(corr)) > 0.1
