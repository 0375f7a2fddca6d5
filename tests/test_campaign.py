"""Campaigns: campaign.yaml read strictly, the joint MAP over the shared map and lens against
one GTSAM graph of every flight, the same on a Dask cluster, resumed after an interruption,
each flight's outputs, refined site and drone files, and a flight that disagrees."""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import gtsam
import numpy as np
import pytest

from fgloc.campaign import load_campaign
from fgloc.campaign.config import campaign_text
from fgloc.campaign.executor import Executor
from fgloc.campaign.solve import OUT_DIR, joint_graph, joint_solve, local_solution, prepare
from fgloc.campaign.simulate import simulate_campaign
from fgloc.errors import ConfigError
from fgloc.graph.config import load_smoother_config

#: Short flights: the climb and ~15 s over the sheets.
DURATION = 22.0
#: Sheets moved before one flight: id -> (dx, dy) m.
MOVED = {4: (0.03, -0.02), 6: (-0.025, 0.02)}


def tight_config():
    cfg = load_smoother_config()
    return dataclasses.replace(cfg, optimizer=dataclasses.replace(
        cfg.optimizer, relative_error_tol=1e-12, absolute_error_tol=1e-12, max_iterations=60))


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    simulate_campaign(root, 5, seed=2, duration=DURATION, moved={4: MOVED})
    # the fourth flight comes later: not in the campaign (it reuses the campaign's map and lens);
    # in the fifth two sheets have moved
    (root / "campaign.yaml").write_text(campaign_text([f"flight_{i:02d}" for i in range(3)]))
    return root


#: The drone's mount shared by the flights' misalignments (campaign.yaml of the solved campaign).
MOUNT_SIGMA = 0.01


def _mount_copy(src: Path, dst: Path) -> Path:
    """The campaign's flights, its drone declaring a shared mount mean."""
    root = _fresh_copy(src, dst)
    (root / "campaign.yaml").write_text(
        "campaign:\n  drones:\n    quad: {mount_mean_sigma: %r}\n  flights:\n" % MOUNT_SIGMA
        + "".join(f"    - {{folder: flight_{i:02d}}}\n" for i in range(3)))
    return root


@pytest.fixture(scope="module")
def solved(campaign_dir, tmp_path_factory):
    """The campaign (a shared mount mean declared) solved to a tight tolerance in this process:
    (root, specs, layout, result)."""
    root = _mount_copy(campaign_dir, tmp_path_factory.mktemp("solved") / "c")
    cfg = tight_config()
    with Executor(workers=1) as ex:
        _, specs, layout, salt, _ = prepare(load_campaign(root), cfg, ex, root / OUT_DIR)
        res = joint_solve(specs, layout, ex, cfg, salt)
    return root, specs, layout, res


@pytest.fixture(scope="module")
def ran(campaign_dir, tmp_path_factory):
    """``fgloc campaign``'s whole run (default config, one process): (root, CampaignRun)."""
    from fgloc.campaign.run import run_campaign
    root = _fresh_copy(campaign_dir, tmp_path_factory.mktemp("ran") / "c")
    return root, run_campaign(load_campaign(root), load_smoother_config(), workers=1)


def _stamps(folder: Path) -> dict:
    """path -> (inode, mtime) of every linearisation file: a file rewritten changes them."""
    return {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in folder.rglob("*.npz")}


def _fresh_copy(src: Path, dst: Path) -> Path:
    """The campaign's flights and campaign.yaml without any outputs."""
    import shutil
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("out", "summary.json"))
    return dst


# --------------------------------------------------------------------------- campaign.yaml
def _write(root: Path, text: str) -> Path:
    (root / "campaign.yaml").write_text(text)
    return root


def test_campaign_yaml_names_its_flights_sites_and_drones(tmp_path):
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
    _write(tmp_path, campaign_text(["a", "b"], name="day1", site="field", drone="quad"))
    c = load_campaign(tmp_path)
    assert c.name == "day1" and c.sites == ("field",) and c.drones == ("quad",)
    assert [f.name for f in c.flights] == ["a", "b"] and [f.index for f in c.flights] == [0, 1]
    assert all(f.site == "field" and f.drone == "quad" for f in c.flights)


@pytest.mark.parametrize("text, words", [
    ("campaign:\n  flights:\n    - {folder: a}\n  colour: red\n", ("line 4", "unknown key 'colour'")),
    ("campaign:\n  flights:\n    - {folder: a, sight: s}\n", ("line 3", "unknown key 'sight'")),
    ("campaign:\n  flights:\n    - {folder: a}\n    - {folder: gone}\n", ("line 4", "flights[1].folder", "gone")),
    ("campaign:\n  sites: {s: {}}\n  flights:\n    - {folder: a, site: t}\n", ("flights[0].site", "'t'")),
    ("campaign:\n  flights:\n    - {folder: a}\n    - {folder: a}\n", ("flights[1].folder", "twice")),
    ("campaign:\n  flights: []\n", ("names no flight",)),
    ("flights:\n  - {folder: a}\n", ("unknown key 'flights'",)),
])
def test_campaign_yaml_errors_are_one_line_naming_file_and_key(tmp_path, text, words):
    (tmp_path / "a").mkdir()
    _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_campaign(tmp_path)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(tmp_path / "campaign.yaml"))
    for w in words:
        assert w in msg, msg


def test_cli_missing_flight_is_one_line_and_writes_nothing(tmp_path):
    (tmp_path / "a").mkdir()
    _write(tmp_path, "campaign:\n  flights:\n    - {folder: a}\n    - {folder: b}\n")
    r = subprocess.run([sys.executable, "-m", "fgloc", "campaign", str(tmp_path), "--no-progress"],
                       capture_output=True, text=True)
    assert r.returncode == 1
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "flights[1].folder" in lines[0] and "'b'" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "campaign.yaml"]


# --------------------------------------------------------------------------- the simulator
def test_simulated_campaign_shares_map_lens_and_mount_but_not_bias_or_clock(campaign_dir):
    import yaml
    truths = [yaml.safe_load((campaign_dir / f"flight_{i:02d}" / "truth.yaml").read_text()) for i in range(3)]
    assert [t["trajectory"] for t in truths] == ["snake", "lawnmower", "cross"]
    for t in truths[1:]:
        assert t["landmarks_true"] == truths[0]["landmarks_true"]
        assert t["camera_true"] == truths[0]["camera_true"]
        assert t["calibration"]["mount_error"] == truths[0]["calibration"]["mount_error"]
        assert t["calibration"]["attitude_bias"] != truths[0]["calibration"]["attitude_bias"]
        assert t["time_offset"] != truths[0]["time_offset"]
    c = load_campaign(campaign_dir)
    assert len(c.flights) == 3


def test_cross_scan_crosses_the_layout_both_ways():
    from fgloc.sim import load_sim_config
    from fgloc.sim.layouts import layout_extent, make_layout
    from fgloc.sim.trajectories import make_path

    cfg = load_sim_config("thesis_sim.yaml").replace(trajectory__kind="cross")
    lm = make_layout(cfg.layout)
    path = make_path(cfg.trajectory, lm)
    t = np.linspace(0.0, path.duration, 4000)
    st = path.state(t)
    lo, hi = layout_extent(lm)
    m = cfg.trajectory.margin
    assert st.p_L[:, 1].min() == pytest.approx(lo[1] - m, abs=1e-6)
    assert st.p_L[:, 1].max() == pytest.approx(hi[1] + m, abs=1e-6)
    assert st.p_L[:, 0].min() == pytest.approx(lo[0] - m, abs=1e-6)
    assert st.p_L[:, 0].max() == pytest.approx(hi[0] + m, abs=1e-6)
    speed = np.linalg.norm(st.v_L[:, :2], axis=1)
    assert speed.max() <= cfg.trajectory.speed * (1 + 1e-6)
    v_num = np.gradient(st.p_L, t, axis=0)          # the jets' velocity is the path's derivative
    assert np.abs(v_num[5:-5] - st.v_L[5:-5]).max() < 1e-3


# --------------------------------------------------------------------------- the joint MAP
@pytest.mark.slow
def test_joint_solve_equals_one_gtsam_graph_of_every_flight(solved):
    root, specs, layout, res = solved
    assert res.stop == "converged"
    graph, start = joint_graph(specs, layout)
    p = gtsam.LevenbergMarquardtParams()
    p.setRelativeErrorTol(1e-12)
    p.setAbsoluteErrorTol(1e-12)
    p.setMaxIterations(100)
    sol = gtsam.LevenbergMarquardtOptimizer(graph, start, p).optimize()
    assert res.cost == pytest.approx(graph.error(sol), rel=1e-9)
    assert any(chr(gtsam.Symbol(k).chr()) == "n" for k in layout.keys)     # the mount mean is shared
    for key in layout.keys:
        mine = res.shared[layout.slice(key)]
        ref = sol.atPoint3(key) if len(mine) == 3 else sol.atVector(key)
        np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-8 * max(1.0, np.abs(ref).max()))
    worst = 0.0
    for spec in specs:
        local = local_solution(spec, res.point)
        n = sum(1 for k in local.keys() if chr(gtsam.Symbol(k).chr()) == "x")
        for k in range(n):
            d = local.atPose3(spec.keys.pose(k)).translation() - sol.atPose3(spec.keys.pose(k)).translation()
            worst = max(worst, float(np.abs(d).max()))
        assert float(local.atVector(spec.keys.ola)[0]) == pytest.approx(float(sol.atVector(spec.keys.ola)[0]),
                                                                         abs=1e-9)
    assert worst <= 1e-6
    # the campaign really moved the shared variables away from the priors' means
    assert np.abs(res.shared - layout.mean).max() > 1e-4


@pytest.mark.slow
def test_dask_cluster_gives_the_same_solution(campaign_dir, solved, tmp_path):
    distributed = pytest.importorskip("distributed")
    ref = solved[3]
    cfg = tight_config()
    root = _mount_copy(campaign_dir, tmp_path / "dask")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        with Executor(scheduler=client) as ex:
            assert ex.backend == "dask" and ex.workers == 2
            _, specs, layout, salt, _ = prepare(load_campaign(root), cfg, ex, root / OUT_DIR)
            res = joint_solve(specs, layout, ex, cfg, salt)
    finally:
        client.close()
        cluster.close()
    np.testing.assert_allclose(res.shared, ref.shared, rtol=0, atol=1e-9)
    assert res.cost == pytest.approx(ref.cost, rel=1e-12)


@pytest.mark.slow
def test_interrupted_campaign_resumes_without_relinearising(campaign_dir, solved, tmp_path):
    ref = solved[3]
    cfg = tight_config()
    root = _mount_copy(campaign_dir, tmp_path / "cut")
    c = load_campaign(root)
    with Executor(workers=1) as ex:
        _, specs, layout, salt, _ = prepare(c, cfg, ex, root / OUT_DIR)
        with pytest.raises(KeyboardInterrupt):
            joint_solve(specs, layout, ex, cfg, salt, stop_after_jobs=7)
        before = _stamps(root / OUT_DIR / "points")
        assert len(before) >= 7
        again = joint_solve(specs, layout, ex, cfg, salt)
    # every linearisation finished before the cut is read back, none is redone
    assert again.reused >= len(before)
    after = _stamps(root / OUT_DIR / "points")
    assert all(after[p] == st for p, st in before.items())
    assert len(after) == len(before) + again.computed
    np.testing.assert_allclose(again.shared, ref.shared, rtol=0, atol=1e-12)
    assert again.cost == pytest.approx(ref.cost, rel=1e-12)


# --------------------------------------------------------------------------- outputs and reuse
@pytest.mark.slow
def test_campaign_outputs_per_flight_summary_and_refined_files(ran):
    from fgloc.flight import read_camera, read_landmarks, read_trajectory_csv

    root, done = ran
    s = json.loads((root / "summary.json").read_text())
    assert s["flights"] == 3 and len(s["per_flight"]) == 3
    lens = s["drones"]["drone"]
    import yaml
    truth = yaml.safe_load((root / "flight_00" / "truth.yaml").read_text())
    K_true = np.array(truth["camera_true"]["K"])
    for name, true in (("fx", K_true[0, 0]), ("fy", K_true[1, 1]), ("cx", K_true[0, 2]), ("cy", K_true[1, 2])):
        assert abs(lens["intrinsics"][name] - true) < 4 * lens["intrinsics_sigma"][name] + 1e-9, name
    for i in range(3):
        tr = read_trajectory_csv(root / f"flight_{i:02d}" / "out" / "campaign" / "trajectory.csv")
        fs = json.loads((root / f"flight_{i:02d}" / "out" / "campaign" / "summary.json").read_text())
        assert fs["estimator"] == "smoother-campaign" and "time_offset" in fs["calibration"]
        assert np.all(np.isfinite(tr.position_sigma)) and np.all(tr.position_sigma > 0)
    for row in s["per_flight"]:
        assert row["campaign_position_rmse"] is not None and row["campaign_position_rmse"] < 0.05
        assert not row["disagrees"]
    lm = read_landmarks(root / OUT_DIR / "site" / "landmarks.yaml")
    cam = read_camera(root / OUT_DIR / "drone" / "camera.yaml")
    assert cam.K[0, 0] == pytest.approx(lens["intrinsics"]["fx"], abs=1e-9)
    pos = s["sites"]["site"]["landmark_positions"]
    for l in lm.landmarks:
        if str(l.id) in pos:
            np.testing.assert_allclose(l.position, pos[str(l.id)], atol=1e-12)
    assert done.summary["linearisations_computed"] > 0
    assert (root / OUT_DIR / "plots" / "rmse_solo_vs_campaign.png").stat().st_size > 0


@pytest.mark.slow
def test_a_flight_whose_sheets_moved_is_named(campaign_dir, ran, tmp_path):
    import shutil

    from fgloc.campaign.run import run_campaign
    root = tmp_path / "moved"
    names = ["flight_00", "flight_01", "flight_04"]
    for name in names:
        shutil.copytree(campaign_dir / name, root / name, ignore=shutil.ignore_patterns("out"))
    for name in names[:2]:                        # the same flights and config: their solo solves are reused
        shutil.copytree(ran[0] / OUT_DIR / "solo" / name, root / OUT_DIR / "solo" / name)
    (root / "campaign.yaml").write_text(campaign_text(names))
    done = run_campaign(load_campaign(root), load_smoother_config(), workers=1)
    assert [s["computed"] for s in done.solos] == [False, False, True]
    flags = [r["disagrees"] for r in done.summary["per_flight"]]
    assert flags == [False, False, True], done.summary["per_flight"]
    assert any(w.startswith("flight_04:") for w in done.summary["warnings"])
    # the same flights with nothing moved agree (the outputs test's campaign)
    assert not any(r["disagrees"] for r in ran[1].summary["per_flight"])


@pytest.mark.slow
def test_a_later_flight_takes_the_campaigns_map_and_lens_as_its_prior(ran):
    from fgloc.camera import INTRINSICS
    from fgloc.flight import read_flight
    from fgloc.graph.build import build_problem

    root, done = ran
    cal = done.summary["calibration"]
    cfg = load_smoother_config()
    later = read_flight(root / "flight_03")
    prob = build_problem(later, cfg, prior_from=cal)
    lens = prob.constants["intrinsics"]
    np.testing.assert_allclose(lens.mean, [cal["intrinsics"][k] for k in INTRINSICS], rtol=0, atol=1e-12)
    np.testing.assert_allclose(lens.sigma, [cal["intrinsics_sigma"][k] for k in INTRINSICS], rtol=0, atol=1e-15)
    for i, key in prob.variables.landmark_keys.items():
        declared = later.landmarks.by_id()[i].position
        np.testing.assert_allclose(prob.initial.atPoint3(key), declared + np.asarray(cal["landmark_offsets"][str(i)]),
                                   atol=1e-12)
    out = root / "flight_03" / "out" / "reuse"
    r = subprocess.run([sys.executable, "-m", "fgloc", "smooth", str(root / "flight_03"), "--calibration",
                        str(root / "summary.json"), "--out", str(out), "--no-progress", "--no-plots"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["priors_from"] == "campaign"
    for k in ("fx", "fy", "cx", "cy"):            # the flight adds information to the campaign's prior
        assert s["calibration"]["intrinsics_sigma"][k] <= cal["intrinsics_sigma"][k] * (1 + 1e-9)
    # landmark offsets are still reported from landmarks.yaml
    some = next(iter(s["calibration"]["landmark_offsets"]))
    assert np.linalg.norm(np.subtract(s["calibration"]["landmark_offsets"][some],
                                      cal["landmark_offsets"][some])) < 0.01


@pytest.mark.slow
def test_killed_campaign_restarts_with_the_same_answer(campaign_dir, ran, tmp_path):
    import os
    import signal
    import time

    root = _fresh_copy(campaign_dir, tmp_path / "killed")
    points = root / OUT_DIR / "points"
    cmd = [sys.executable, "-m", "fgloc", "campaign", str(root), "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if points.is_dir() and len(list(points.rglob("*.npz"))) >= 5:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the campaign finished before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    before = _stamps(points)
    assert not (root / "summary.json").exists()
    for p in points.rglob("*.npz"):                          # written atomically: every file whole
        with np.load(p) as z:
            assert np.isfinite(float(z["cost"]))
    r = subprocess.run(cmd + ["--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    ref = ran[1].summary
    after = _stamps(points)
    assert all(after[p] == st for p, st in before.items())              # nothing finished was redone
    assert s["linearisations_reused"] >= len(before)
    assert len(after) == len(before) + s["linearisations_computed"]
    for k, v in ref["calibration"]["intrinsics"].items():
        assert s["calibration"]["intrinsics"][k] == pytest.approx(v, abs=1e-9)


def test_mount_mean_factor_jacobians_match_numerical_derivatives():
    from fgloc.campaign.flightjob import mount_mean_error
    from fgloc.frames import so3_exp

    rng = np.random.default_rng(3)
    mu = rng.normal(size=3) * 0.02
    M = so3_exp(rng.normal(size=3) * 0.03)
    e, Hm, Hmu = mount_mean_error(mu, M)
    np.testing.assert_allclose(so3_exp(e), so3_exp(mu).T @ M, atol=1e-12)
    h = 1e-6
    num_m = np.column_stack([(mount_mean_error(mu, M @ so3_exp(h * d))[0] - mount_mean_error(mu, M @ so3_exp(-h * d))[0])
                             / (2 * h) for d in np.eye(3)])
    num_mu = np.column_stack([(mount_mean_error(mu + h * d, M)[0] - mount_mean_error(mu - h * d, M)[0]) / (2 * h)
                              for d in np.eye(3)])
    np.testing.assert_allclose(Hm, num_m, atol=1e-7)
    np.testing.assert_allclose(Hmu, num_mu, atol=1e-7)


def test_mount_mean_sigma_must_be_positive(tmp_path):
    (tmp_path / "a").mkdir()
    _write(tmp_path, "campaign:\n  drones:\n    q: {mount_mean_sigma: -1}\n  flights:\n    - {folder: a}\n")
    with pytest.raises(ConfigError, match="mount_mean_sigma"):
        load_campaign(tmp_path)


def test_cli_simulate_campaign_writes_flights_and_campaign_yaml(tmp_path, capsys):
    from fgloc.cli import main

    assert main(["simulate", str(tmp_path / "day"), "--campaign", "2", "--duration", "12", "--world", "real",
                 "--no-progress"]) == 0
    assert "2 flights (snake, lawnmower" in capsys.readouterr().out
    c = load_campaign(tmp_path / "day")
    assert [f.name for f in c.flights] == ["flight_00", "flight_01"]
    for f in c.flights:
        assert (f.folder / "detections.csv").is_file() and (f.folder / "truth.yaml").is_file()
    assert main(["simulate", str(tmp_path / "x"), "--campaign", "0"]) == 1
