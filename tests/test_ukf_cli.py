"""`fgloc ukf` on a flight written by another tool (tests/foreign_flight.py, by hand) and on
a simulated one; `fgloc demo`; user errors as one line and exit status 1."""
import json

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.flight import read_trajectory_csv, read_tum
from tests.foreign_flight import write_foreign_flight

REQUIRED = ("estimator", "landmark_alignment_angle", "landmark_alignment_sigma", "frames", "frames_with_landmarks")


def test_ukf_on_foreign_flight(tmp_path, capsys):
    root = tmp_path / "flight"
    truth = write_foreign_flight(root, n_frames=20)
    assert main(["ukf", str(root), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "thesis Table 6.2" in out and "X-error" in out
    d = root / "out" / "ukf"
    t, p, q = read_tum(d / "trajectory.tum")
    assert len(t) == 20 and np.allclose(t, truth["t"])
    assert np.abs(p - truth["p_L"]).max() < 2e-3                     # noise-free folder: mm
    traj = read_trajectory_csv(d / "trajectory.csv")
    assert np.allclose(traj.p_L, p) and np.all(traj.position_sigma > 0)
    summary = json.loads((d / "summary.json").read_text())
    assert all(k in summary for k in REQUIRED) and summary["estimator"] == "ukf" and summary["frames"] == 20
    assert abs(summary["landmark_alignment_angle"] - truth["o_la"]) < 1e-3
    acc = summary["accuracy"]
    assert acc["x_cm"] < 0.2 and acc["frames_with_landmarks_evaluated"] == summary["frames_with_landmarks"]


def test_ukf_out_option_and_no_groundtruth(tmp_path, capsys):
    root = tmp_path / "flight"
    write_foreign_flight(root, n_frames=12, groundtruth=False)
    out_dir = tmp_path / "elsewhere"
    assert main(["ukf", str(root), "--out", str(out_dir), "--no-progress"]) == 0
    assert "thesis Table 6.2" not in capsys.readouterr().out
    summary = json.loads((out_dir / "summary.json").read_text())
    assert "accuracy" not in summary and summary["frames"] == 12
    assert not (root / "out").exists()


def test_ukf_user_errors_are_one_line(tmp_path, capsys):
    assert main(["ukf", str(tmp_path / "missing"), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("fgloc: error:") and len(err.splitlines()) == 1
    # a flight whose detections all name a landmark absent from landmarks.yaml
    root = tmp_path / "flight"
    write_foreign_flight(root, n_frames=6)
    lines = (root / "detections.csv").read_text().splitlines()
    head = lines[0].split(",")
    col = head.index("landmark_id")
    rows = [",".join(str(70 + int(c)) if i == col else c for i, c in enumerate(r.split(","))) for r in lines[1:]]
    (root / "detections.csv").write_text("\n".join([lines[0]] + rows) + "\n")
    assert main(["ukf", str(root), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip()
    assert "no known landmark" in err and "70" in err and len(err.splitlines()) == 1
    # a config with an unknown key
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("ukf:\n  alpha: 1.0\n  sigma_points: 15\n")
    assert main(["ukf", str(root), "--config", str(cfg)]) == 1
    assert "sigma_points" in capsys.readouterr().err


@pytest.mark.slow
def test_demo_prints_table_and_writes_summary(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--seed", "3", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "thesis Table 6.2" in text and "ukf" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == 3 and summary["thesis_table_6_2"]["y_cm"] == 4.6
    acc = summary["accuracy"]["ukf"]
    assert 0 < acc["x_cm"] < 2.0 and acc["frames_with_landmarks_evaluated"] > 50
    assert (out / "out" / "ukf" / "trajectory.tum").is_file() and (out / "groundtruth.csv").is_file()
    # `fgloc ukf` on the folder the demo simulated gives the same figures
    assert main(["ukf", str(out), "--out", str(tmp_path / "again"), "--no-progress"]) == 0
    again = json.loads((tmp_path / "again" / "summary.json").read_text())["accuracy"]
    assert again["x_cm"] == pytest.approx(acc["x_cm"], rel=1e-12)
