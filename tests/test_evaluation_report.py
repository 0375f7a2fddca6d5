"""``fgloc report`` under Agg on a short simulated flight: well-formed self-contained HTML with
every referenced figure present, metrics checked against the simulator's truth, a flight
without groundtruth, Monte Carlo, and per-landmark residuals that find a misplaced landmark."""
from __future__ import annotations

import base64
import csv
import dataclasses
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.evaluation.metrics import chi2_interval
from fgloc.report import build_report
from fgloc.evaluation.residuals import landmark_residuals
from fgloc.flight import Landmark

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def short_sim_config():
    from fgloc.config import config_path
    from fgloc.sim import load_sim_config
    # five landmarks: a ~20 s flight instead of the thesis's 33 s
    return load_sim_config(config_path("thesis_sim.yaml")).replace(layout__n_landmarks=5)


@pytest.fixture(scope="module")
def sim_flight(tmp_path_factory, short_sim_config):
    from fgloc.sim import simulate, write_simulation
    out = tmp_path_factory.mktemp("flight")
    result = simulate(short_sim_config, seed=3)
    write_simulation(result, out)
    return out, result


def _parse(html_text: str) -> ET.Element:
    assert html_text.startswith("<!DOCTYPE html>")
    return ET.fromstring(html_text.split("\n", 1)[1])          # well formed: parses as XML


def _check_figures(root: ET.Element, out_dir) -> list[str]:
    files = []
    for img in root.iter("img"):
        src = img.get("src")
        assert src.startswith("data:image/png;base64,")          # embedded: opens offline
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data[:8] == PNG_MAGIC
        name = img.get("data-file")
        assert (out_dir / name).read_bytes() == data             # the PNG beside it is the same figure
        files.append(name)
    for a in root.iter("a"):
        assert (out_dir / a.get("href")).is_file()
    assert not list(root.iter("script"))
    return files


def test_report_on_simulated_flight(sim_flight, tmp_path):
    flight_dir, sim = sim_flight
    out = tmp_path / "report"
    res = build_report(flight_dir, out, smoother_modes=(), progress=False)   # UKF only: fast, always present
    assert "ukf" in res.metrics["estimators"]
    root = _parse((out / "report.html").read_text(encoding="utf-8"))
    files = _check_figures(root, out)
    for expected in ("xy.png", "altitude.png", "errors_ukf.png", "orientation.png", "covariance_update.png",
                     "visibility.png", "o_la.png", "residuals_ukf.png", "nees.png"):
        assert expected in files
    assert sorted(files) == sorted(res.metrics["figures"])
    text = "".join(root.itertext())
    assert "thesis Table 6.2" in text and "thesis Table 7.1" in text

    # metrics.csv against an independent computation from the simulator's truth: frames and
    # groundtruth share their stamps, so the error is a plain difference
    rows = {r["estimator"]: r for r in csv.DictReader((out / "metrics.csv").open())}
    tr = res.metrics["estimators"]["ukf"]
    from fgloc.flight import read_trajectory_csv
    est = read_trajectory_csv(out / "estimators" / "ukf" / "trajectory.csv")
    vis = est.landmarks_in_view > 0
    assert np.array_equal(est.t, sim.truth.t)
    err = est.p_L - sim.truth.p_L
    mae = np.mean(np.abs(err[vis]), axis=0) * 100
    np.testing.assert_allclose([float(rows["ukf"][c]) for c in ("x_cm", "y_cm", "z_cm")], mae, rtol=1e-4)
    ape = 100 * math.sqrt(np.mean(np.sum(err ** 2, axis=1)))
    assert float(rows["ukf"]["ape_rmse_cm"]) == pytest.approx(ape, rel=1e-4)
    assert tr["row"]["o_la_deg"] == pytest.approx(math.degrees(sim.truth.o_la), abs=1.0)
    data = json.loads((out / "metrics.json").read_text())
    assert data["groundtruth"] is True and data["estimators"]["ukf"]["evaluation"]["pairs"] == len(est)
    assert data["truth"]["o_la"] == pytest.approx(sim.truth.o_la)


def test_report_without_groundtruth_says_so(sim_flight, tmp_path, capsys):
    import shutil
    flight_dir, _ = sim_flight
    bare = tmp_path / "bare"
    shutil.copytree(flight_dir, bare, ignore=shutil.ignore_patterns("groundtruth.csv", "truth.yaml", "out"))
    out = tmp_path / "report"
    rc = main(["report", str(bare), "--out", str(out), "--smoother", "--no-progress"])
    assert rc == 0
    root = _parse((out / "report.html").read_text(encoding="utf-8"))
    files = _check_figures(root, out)
    text = " ".join(root.itertext())
    assert "no groundtruth.csv" in text.replace("  ", " ")
    assert not any(f.startswith("errors_") or f == "nees.png" for f in files)
    assert {"xy.png", "altitude.png", "covariance_update.png", "residuals_ukf.png"} <= set(files)
    assert "Accuracy" not in text
    row = next(csv.DictReader((out / "metrics.csv").open()))
    assert row["estimator"] == "ukf" and row["x_cm"] == "" and float(row["mean_sigma_x_cm"]) > 0


def test_report_reuses_outputs_and_runs_monte_carlo(sim_flight, tmp_path, short_sim_config):
    flight_dir, _ = sim_flight
    first = build_report(flight_dir, tmp_path / "a", smoother_modes=(), progress=False)
    # put the UKF's outputs where `fgloc ukf` writes them: the report reuses them
    import shutil
    reuse_flight = tmp_path / "flight"
    shutil.copytree(flight_dir, reuse_flight)
    shutil.copytree(tmp_path / "a" / "estimators" / "ukf", reuse_flight / "out" / "ukf")
    res = build_report(reuse_flight, tmp_path / "b", smoother_modes=(), progress=False, runs=2,
                       sim_config=short_sim_config)
    assert res.metrics["estimators"]["ukf"]["row"]["source"].endswith("ukf")
    assert res.metrics["estimators"]["ukf"]["row"]["x_cm"] == pytest.approx(
        first.metrics["estimators"]["ukf"]["row"]["x_cm"], rel=1e-6)
    mc = res.metrics["monte_carlo"]
    assert mc["runs"] == 2 and list(mc["nees_band"]) == pytest.approx(list(chi2_interval(3, 2, 0.95)))
    m = mc["estimators"]["ukf"]["metrics"]
    assert m["x_cm"]["mean"] > 0 and m["x_cm"]["sd"] >= 0 and abs(m["o_la_error_deg"]["mean"]) < 1.0
    assert "monte_carlo_nees.png" in res.metrics["figures"]
    _check_figures(_parse(res.html_path.read_text(encoding="utf-8")), tmp_path / "b")


def test_residuals_flag_the_misplaced_landmark(sim_flight):
    _, sim = sim_flight
    flight = sim.flight
    from fgloc.trajectory import Trajectory
    n = len(sim.truth.t)
    truth_traj = Trajectory(t=sim.truth.t, p_L=sim.truth.p_L, R_L_B=sim.truth.R_L_B,
                            position_cov=np.broadcast_to(np.eye(3) * 1e-6, (n, 3, 3)).copy(),
                            attitude_sigma=np.zeros((n, 3)), o_la=sim.truth.o_la, o_la_sigma=0.0,
                            landmarks_in_view=np.array([len(v) for v in sim.truth.visible]), estimator="truth")
    res = landmark_residuals(truth_traj, flight.detections, flight.camera, flight.landmarks)
    assert res.flagged == ()                                    # the true pose sees every landmark where mapped
    assert np.all(res.rms_offset < 0.01)
    seen = sorted(set(flight.detections.landmark_id.tolist()))
    bad = seen[len(seen) // 2]
    moved = tuple(Landmark(lm.id, lm.position + (np.array([0.0, 0.08, 0.0]) if lm.id == bad else 0.0), lm.yaw)
                  for lm in flight.landmarks.landmarks)
    wrong_map = dataclasses.replace(flight.landmarks, landmarks=moved)
    res = landmark_residuals(truth_traj, flight.detections, flight.camera, wrong_map)
    assert res.flagged == (bad,)
    i = list(res.ids).index(bad)
    np.testing.assert_allclose(res.mean_offset_L[i], [0.0, -0.08, 0.0], atol=0.01)


def test_report_cli_errors(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nowhere"), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("fgloc: error:") and "\n" not in err


def test_report_default_output_is_reused(sim_flight, tmp_path, capsys):
    import shutil
    flight_dir, _ = sim_flight
    fl = tmp_path / "flight"
    shutil.copytree(flight_dir, fl)
    assert main(["report", str(fl), "--smoother", "--no-progress"]) == 0
    assert (fl / "out" / "report" / "report.html").is_file()
    assert (fl / "out" / "ukf" / "trajectory.csv").is_file()          # where `fgloc ukf` writes
    capsys.readouterr()
    assert main(["report", str(fl), "--smoother", "--no-progress"]) == 0
    assert "reusing" in capsys.readouterr().err
    data = json.loads((fl / "out" / "report" / "metrics.json").read_text())
    assert data["estimators"]["ukf"]["row"]["source"] == str(fl / "out" / "ukf")


def test_rejection_summary_mean_nis_is_the_normalised_innovation_squared():
    """The per-landmark mean NIS is y^T S^-1 y of the UKF's updates (chi-square(3) mean 3 when
    consistent), checked on a 1-D update worked by hand: x = 0, P = 1, z = 2, R = 1 gives
    y = 2, S = 2, NIS = 2 (not its square)."""
    from types import SimpleNamespace

    from fgloc.report import EstimatorRun, rejection_summary
    from ukf_baseline import ScaledSigmaPoints, UnscentedKalmanFilter

    ukf = UnscentedKalmanFilter(1, 1, lambda x: x, lambda x: x, ScaledSigmaPoints(1, 1.08, 2.0, 0.0))
    ukf.x, ukf.P = np.zeros(1), np.eye(1)
    inn = []
    for lid, z, gate in ((4, 2.0, None), (4, 0.0, None), (9, 30.0, 9.0)):
        applied = ukf.update(np.array([z]), R=np.eye(1), gate=gate)
        inn.append({"frame": 0, "landmark_id": lid, "y": ukf.y.copy(), "S": ukf.S.copy(),
                    "mahalanobis": ukf.mahalanobis, "applied": applied})
    # by hand: first update y = 2, S = 2 -> 2; then x = 1, P = 1/2: y = -1, S = 3/2 -> 2/3
    run = EstimatorRun("ukf", SimpleNamespace(info={}), "run", ukf_run=SimpleNamespace(innovations=inn))
    per = {p["landmark_id"]: p for p in rejection_summary(run)["ukf_updates"]}
    assert per[4]["mean_nis"] == pytest.approx((2.0 + 2.0 / 3.0) / 2.0, rel=1e-9)
    assert per[4]["rejected"] == 0 and per[9]["rejected"] == 1
    # then x = 2/3, P = 1/3; the gated z = 30: y = 88/3, S = 4/3 -> (88/3)^2 / (4/3), rejected
    assert per[9]["mean_nis"] == pytest.approx((88.0 / 3.0) ** 2 / (4.0 / 3.0), rel=1e-9)


# --------------------------------------------------------------------------- first screen, browser
@pytest.fixture(scope="module")
def full_report(sim_flight, tmp_path_factory):
    """The UKF and the batch smoother (default measurement model, which `fgloc smooth` also
    wrote into FLIGHT/out/smoother-batch/) plus fixed-lag, with calibration results and a
    warning in the default smoother's summary.json."""
    import shutil
    flight_dir, _ = sim_flight
    fl = tmp_path_factory.mktemp("full") / "flight"
    shutil.copytree(flight_dir, fl, ignore=shutil.ignore_patterns("out"))
    assert main(["smooth", str(fl), "--no-progress", "--no-plots"]) == 0
    summary_path = fl / "out" / "smoother-batch" / "summary.json"
    summary = json.loads(summary_path.read_text())
    summary["calibration"] = {"time_offset": 0.01234, "time_offset_sigma": 0.00056,
                              "camera_misalignment": [0.001, -0.002, 0.0005],
                              "camera_misalignment_sigma": [0.0001, 0.0001, 0.0002],
                              "readout_time": 0.0305, "landmark_offsets": {"3": {"offset": [0.004, -0.001, 0.0]},
                                                                         "1": [0.0, 0.002, -0.0005]}}
    summary["warnings"] = ["smoother: a test warning about the flight"]
    summary_path.write_text(json.dumps(summary))
    res = build_report(fl, models=("corners",), smoother_modes=("batch", "fixed-lag"), progress=False)
    return fl, res


def _text(html_text: str) -> str:
    return " ".join(_parse(html_text).itertext())


def test_first_screen_is_ukf_against_the_default_smoother(full_report):
    fl, res = full_report
    page = res.html_path.read_text(encoding="utf-8")
    root = _parse(page)
    body = root.find("body")
    h2 = [e for e in body.iter() if e.tag == "h2"]
    assert h2[0].text.startswith("Thesis UKF or smoother-batch")
    # the first section holds the head-to-head table and the two first-screen figures, before any other h2
    first = page.split("<h2>", 2)[1]
    assert "compare.png" in first and "xy_main.png" in first and "errors_ukf.png" not in first
    assert "thesis Table 6.2" in first
    # duplicates shown once: the report's batch run with the default model is the folder `fgloc smooth` wrote
    assert res.metrics["default_smoother"] == "smoother-batch"
    assert res.metrics["duplicates"] == {"smoother-batch": ["smoother-batch-corners"]}   # the default: corners
    assert "smoother-batch-corners" not in res.metrics["estimators"]
    # the head-to-head figures against an independent computation from the two trajectory files
    from fgloc.flight import read_trajectory_csv
    u = read_trajectory_csv(fl / "out" / "ukf" / "trajectory.csv")
    b = read_trajectory_csv(fl / "out" / "smoother-batch" / "trajectory.csv")
    seen = (u.landmarks_in_view > 0) & (b.landmarks_in_view > 0)
    np.testing.assert_allclose(res.metrics["head_to_head"]["mean_abs_diff_mm"],
                               1000 * np.mean(np.abs(u.p_L[seen] - b.p_L[seen]), axis=0), rtol=1e-6)
    h = res.metrics["head_to_head"]["mean_abs_diff_mm"]
    assert f"{h[0]:.2f} / {h[1]:.2f} / {h[2]:.2f} mm" in _text(page)


def test_report_text_has_no_reprs_links_or_empty_headers(full_report):
    import re
    _, res = full_report
    page = res.html_path.read_text(encoding="utf-8")
    root = _parse(page)
    assert not list(root.iter("a")) and not list(root.iter("script")) and not list(root.iter("link"))
    for th in root.iter("th"):
        assert "".join(th.itertext()).strip()                       # no empty header cell
    text = _text(page)
    assert not re.search(r"\d\.\d{9,}", text)                       # no full-precision float reprs
    assert not re.search(r"\[(\d+, ){8,}", text)                    # no long row lists
    assert "{'" not in text and "np.float" not in text


def test_report_calibration_and_warnings(full_report):
    _, res = full_report
    text = _text(res.html_path.read_text(encoding="utf-8"))
    cal = text.split("Calibration", 1)[1]
    assert "+12.340 ms ± 0.560 ms" in cal                          # s -> ms
    d = np.degrees([0.001, -0.002, 0.0005])
    assert f"[{d[0]:+.3f}, {d[1]:+.3f}, {d[2]:+.3f}] deg" in cal     # rad -> deg
    assert "30.500 ms" in cal                                       # readout time
    assert "+4.00" in cal and "-1.00" in cal and "+2.00" in cal and "-0.50" in cal    # landmark offsets, mm
    assert "a test warning about the flight" in text


def test_report_colours_are_distinct_and_sigma_statistics_use_frames_with_landmarks(full_report):
    from fgloc.evaluation import plots
    from fgloc.flight import read_trajectory_csv
    fl, res = full_report
    names = list(res.metrics["estimators"])
    cmap = plots.colour_map(names, "ukf", "smoother-batch")
    assert cmap["ukf"] == "tab:red" and cmap["smoother-batch"] == "tab:blue" and len(set(cmap.values())) == len(names)
    for n in names:
        tr = read_trajectory_csv((fl / "out" / n / "trajectory.csv"))
        seen = tr.landmarks_in_view > 0
        row = res.metrics["estimators"][n]["row"]
        assert row["mean_sigma_x_cm"] == pytest.approx(100 * tr.position_sigma[seen, 0].mean(), rel=1e-6)


def test_error_axes_are_fitted_to_the_frames_with_landmarks(sim_flight):
    from fgloc.evaluation import plots
    from fgloc.evaluation.metrics import evaluate_trajectory
    from ukf_baseline import load_ukf_config, run_ukf
    _, sim = sim_flight
    tr = run_ukf(sim.flight, load_ukf_config(), progress=False)
    ev = evaluate_trajectory(tr, sim.truth.t, sim.truth.p_L, None, max_dt=0.1)
    seen = ev.with_landmarks
    assert (~seen).any() and np.abs(ev.err[~seen]).max() > 3 * np.abs(ev.err[seen]).max()    # the premise
    fig = plots.plot_errors_compared([("ukf", "tab:red", ev)], k=3.0)
    for i, ax in enumerate(fig.axes[:3]):
        lo, hi = ax.get_ylim()
        inside = max(np.abs(ev.err[seen, i]).max(), 3 * ev.sigma[seen, i].max()) * 1000
        assert hi == pytest.approx(-lo) and inside <= hi <= 1.2 * inside
        assert ax.get_ylabel().endswith("[mm]")


def test_browser_helper_sees_console_errors_and_requests(tmp_path):
    from tests.browser import CHROMIUM, INSTALL_HINT, load_in_chromium
    if not CHROMIUM.is_file():
        pytest.skip(f"{CHROMIUM} is absent (install: {INSTALL_HINT})")
    page = tmp_path / "bad.html"
    page.write_text('<!DOCTYPE html><html><head><meta charset="utf-8"/></head><body><img src="missing.png"/>'
                    '<script>console.error("deliberate")</script></body></html>')
    got = load_in_chromium(page, tmp_path / "profile")
    assert got.loaded, got.events[-20:]
    assert any("deliberate" in e for e in got.console_errors)
    assert any("missing.png" in e for e in got.console_errors)      # a broken relative link shows


def test_report_loads_in_a_real_browser_with_no_console_error_and_no_request(full_report, tmp_path):
    import shutil
    from tests.browser import CHROMIUM, INSTALL_HINT, load_in_chromium
    if not CHROMIUM.is_file():
        pytest.skip(f"{CHROMIUM} is absent (install: {INSTALL_HINT})")
    _, res = full_report
    moved = tmp_path / "elsewhere" / "report.html"                  # the file alone, moved
    moved.parent.mkdir()
    shutil.copy(res.html_path, moved)
    got = load_in_chromium(moved, tmp_path / "profile")
    assert got.loaded, got.events[-20:]
    assert got.console_errors == []
    others = [u for u in got.requests if not u.startswith("data:") and u != moved.resolve().as_uri()]
    assert others == [] and sum(u.startswith("data:image/png") for u in got.requests) >= 1


def test_report_names_the_ukf_preset_and_its_warning(sim_flight, tmp_path):
    flight_dir, _ = sim_flight
    res = build_report(flight_dir, tmp_path / "r", smoother_modes=(), progress=False, ukf_config="thesis_as_implemented")
    text = _text(res.html_path.read_text(encoding="utf-8"))
    assert "thesis defects switched on: attitude_lag_frames, velocity: frame" in text
    warnings = text.split("Warnings", 1)[1]
    assert "inconsistent innovations" in warnings               # the one-frame-late attitude shows in the NIS


def test_report_reruns_an_output_older_than_the_flight(tmp_path):
    """An estimator output written from other inputs (the flight re-simulated since) is not
    reused: the report runs it again on the flight as it is now."""
    from fgloc.cli import main
    from fgloc.sim import SimConfig, simulate, write_simulation
    flight = tmp_path / "flight"
    write_simulation(simulate(SimConfig().replace(duration=12.0), seed=1), flight)
    assert main(["ukf", str(flight), "--no-progress", "--no-plots"]) == 0
    old = json.loads((flight / "out" / "ukf" / "summary.json").read_text())
    write_simulation(simulate(SimConfig().replace(duration=16.0), seed=2), flight)     # the flight changed
    messages = []
    res = build_report(flight, models=(), smoother_modes=(), progress=False, echo=messages.append)
    new = json.loads((flight / "out" / "ukf" / "summary.json").read_text())
    assert any("written from other inputs" in m for m in messages)
    assert new["frames"] == 81 != old["frames"] and new["input_fingerprint"] != old["input_fingerprint"]
    assert res.metrics is not None
