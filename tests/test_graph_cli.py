"""``fgloc smooth`` end to end on a flight written by another tool (tests/foreign_flight.py),
and the smoother's config file."""
from __future__ import annotations

import json

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.errors import ConfigError
from fgloc.flight import read_trajectory_csv, read_tum
from fgloc.graph import SmootherConfig, load_smoother_config
from tests.foreign_flight import write_foreign_flight


@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    root = tmp_path_factory.mktemp("foreign") / "flight"
    truth = write_foreign_flight(root, n_frames=25)
    return root, truth


@pytest.mark.parametrize("args,name", [([], "smoother-batch"),
                                       (["--mode", "fixed-lag", "--lag", "1.0"], "smoother-fixed-lag"),
                                       (["--measurement", "corners"], "smoother-batch")])
def test_fgloc_smooth_on_a_foreign_flight(foreign, tmp_path, capsys, args, name):
    root, truth = foreign
    out = tmp_path / "out"
    assert main(["smooth", str(root), "--out", str(out), "--no-progress", "--no-plots"] + args) == 0
    text = capsys.readouterr().out
    assert f"{name}: 25 frames (25 with landmarks)" in text
    assert "O_LA = 0.30000" in text and "down-weighted" in text and "X-error" in text
    tr = read_trajectory_csv(out / "trajectory.csv")
    t, p, q = read_tum(out / "trajectory.tum")
    np.testing.assert_allclose(tr.t, truth["t"])
    np.testing.assert_allclose(p, truth["p_L"], atol=1e-5)       # the folder is noise-free
    summary = json.loads((out / "summary.json").read_text())
    assert summary["estimator"] == name
    assert summary["landmark_alignment_angle"] == pytest.approx(truth["o_la"], abs=1e-6)
    assert summary["frames_with_landmarks"] == 25
    assert summary["accuracy"]["x_cm"] < 1e-3


def test_fgloc_smooth_default_output_folder_and_plots(foreign, capsys):
    root, _ = foreign
    assert main(["smooth", str(root), "--no-progress"]) == 0
    out = root / "out" / "smoother-batch"
    assert (out / "trajectory.tum").is_file() and (out / "xy.png").is_file()


def test_fgloc_smooth_bad_input_is_one_line(tmp_path, capsys):
    import yaml
    root = tmp_path / "flight"
    write_foreign_flight(root, n_frames=10)
    lines = (root / "detections.csv").read_text().splitlines()
    col = lines[0].split(",").index("landmark_id")
    seen = {int(float(line.split(",")[col])) for line in lines[1:] if line.strip()}
    lm = yaml.safe_load((root / "landmarks.yaml").read_text())
    lm["landmarks"] = [d for d in lm["landmarks"] if d["id"] not in seen]     # every detection unknown
    (root / "landmarks.yaml").write_text(yaml.safe_dump(lm))
    assert main(["smooth", str(root), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no landmark was seen" in err[0] and str(sorted(seen)) in err[0]
    assert main(["smooth", str(root), "--lag", "-1", "--mode", "fixed-lag"]) == 1
    assert "--lag: expected a positive number" in capsys.readouterr().err
    assert main(["smooth", str(root), "--config", str(tmp_path / "missing.yaml")]) == 1
    assert "missing.yaml" in capsys.readouterr().err


def test_shipped_config_equals_the_defaults(tmp_path):
    assert load_smoother_config() == SmootherConfig()
    bad = tmp_path / "s.yaml"
    bad.write_text("smoother:\n  robust:\n    kernal: huber\n")
    with pytest.raises(ConfigError, match=r"s.yaml: line 3: smoother.robust: unknown key 'kernal'"):
        load_smoother_config(bad)
    bad.write_text("smoother:\n  fixed_lag:\n    lag: -2\n")
    with pytest.raises(ConfigError, match=r"s.yaml: fixed_lag.lag must be > 0"):
        load_smoother_config(bad)


@pytest.mark.slow
def test_smooth_and_ukf_print_what_detection_did(tmp_path, capsys):
    """A flight with images/ but no detections.csv: the CLI detects first and says so in one
    line (frames used / skipped, detections, unknown ids), checked against the files."""
    import shutil
    from dataclasses import replace

    import yaml

    from fgloc.flight import read_detections
    from fgloc.sim import load_sim_config, simulate, write_simulation
    from fgloc.vision.render import RenderConfig, render_flight

    sim = load_sim_config()
    sim = replace(sim, frame_rate=1.0, duration=14.0, camera=replace(sim.camera, resolution_scale=0.3),
                  layout=replace(sim.layout, n_landmarks=5))
    result = simulate(sim, seed=4)
    root, other = tmp_path / "flight", tmp_path / "other"
    write_simulation(result, root)
    (root / "detections.csv").unlink()
    render_flight(result, root, RenderConfig(), rng=4, progress=False)
    shutil.copytree(root, other)
    n = len(result.truth.t)

    assert main(["smooth", str(root), "--no-progress", "--no-plots", "--out", str(tmp_path / "o1")]) == 0
    lines = [s for s in capsys.readouterr().err.splitlines() if s.startswith("smooth: detection:")]
    det = read_detections(root / "detections.csv")
    assert len(lines) == 1 and len(det.frame) > 0
    assert (f"{n} of {n} frames used (0 from the cache), 0 skipped; {len(det.frame)} detections in "
            f"{len(set(det.frame.tolist()))} frames; unknown ids: none") in lines[0]
    assert main(["smooth", str(root), "--no-progress", "--no-plots", "--out", str(tmp_path / "o2")]) == 0
    assert "detection:" not in capsys.readouterr().err          # current detections.csv: nothing ran

    # the UKF on a copy with one unreadable image and one landmark missing from landmarks.yaml
    gone = int(np.bincount(det.landmark_id).argmax())
    lm = yaml.safe_load((other / "landmarks.yaml").read_text())
    lm["landmarks"] = [d for d in lm["landmarks"] if d["id"] != gone]
    (other / "landmarks.yaml").write_text(yaml.safe_dump(lm))
    empty = sorted(set(range(n)) - set(det.frame.tolist()))[0]         # a frame without landmarks
    frames_csv = (other / "frames.csv").read_text().splitlines()
    name = next(s.split(",")[-1] for s in frames_csv[1:] if int(s.split(",")[0]) == empty)
    (other / "images" / name).write_bytes(b"not an image")
    assert main(["ukf", str(other), "--no-progress", "--no-plots", "--out", str(tmp_path / "o3")]) == 0
    lines = [s for s in capsys.readouterr().err.splitlines() if s.startswith("ukf: detection:")]
    n_gone = int(np.sum(det.landmark_id == gone))
    assert len(lines) == 1
    assert (f"{n - 1} of {n} frames used (0 from the cache), 1 skipped (1 unreadable); "
            f"{len(det.frame) - n_gone} detections") in lines[0]
    assert f"unknown ids: {gone} x{n_gone};" in lines[0]


def test_no_calibration_writes_its_own_folder_and_the_report_finds_both(foreign, capsys):
    import shutil
    root, _ = foreign
    out = root / "out"
    shutil.rmtree(out, ignore_errors=True)
    assert main(["smooth", str(root), "--no-progress", "--no-plots"]) == 0
    calibrated = (out / "smoother-batch" / "trajectory.csv").read_text()
    assert main(["smooth", str(root), "--no-progress", "--no-plots", "--no-calibration"]) == 0
    assert "smoother-batch-nocal: 25 frames" in capsys.readouterr().out
    assert (out / "smoother-batch" / "trajectory.csv").read_text() == calibrated      # left alone
    nocal = json.loads((out / "smoother-batch-nocal" / "summary.json").read_text())
    assert nocal["estimator"] == "smoother-batch-nocal" and nocal["calibration_enabled"] is False
    assert json.loads((out / "smoother-batch" / "summary.json").read_text())["calibration_enabled"] is True
    assert main(["report", str(root), "--no-progress", "--no-ukf", "--smoother"]) == 0
    # the noise-free flight gives both the same trajectory: shown once, under both names
    html = (out / "report" / "report.html").read_text()
    assert "smoother-batch-nocal" in html


def test_report_reuses_fgloc_smooths_run_says_so_and_keeps_whole_warnings(foreign, capsys):
    root, _ = foreign
    out = root / "out"
    assert main(["smooth", str(root), "--no-progress", "--no-plots"]) == 0
    summary_path = out / "smoother-batch" / "summary.json"
    summary = json.loads(summary_path.read_text())
    long = ("camera_misalignment about camera z is not observable in this flight: it stays at its prior, and so "
            "does every figure that rests on it, which this sentence goes on to say in full")
    assert len(long) > 120
    summary["warnings"] = [long]
    summary_path.write_text(json.dumps(summary))
    model = summary["measurement_model"]
    capsys.readouterr()
    assert main(["report", str(root), "--no-progress", "--no-ukf", "--smoother", "batch", "--modes", model,
                 "--out", str(out / "r")]) == 0
    err = capsys.readouterr().err
    assert f"reusing {out / 'smoother-batch'}/ for smoother-batch-{model}" in err
    assert "running" not in err
    assert long in (out / "r" / "report.html").read_text()
