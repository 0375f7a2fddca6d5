"""The command line's conventions, the same for every command: results on stdout, status
lines on stderr, ``--json`` summaries, ``--no-progress`` on every long command, a quiet exit
on a closed pipe, ``--lag`` refused in batch mode; and ``fgloc ukf --gate`` / its warnings."""
import json
import os
import shutil
import subprocess
import sys

import pytest

from fgloc.cli import EXIT_BROKEN_PIPE, build_parser, main
from fgloc.evaluation.outliers import reassign_landmark_ids
from fgloc.flight import read_flight, write_detections
from fgloc.sim import load_sim_config, simulate, write_simulation

LONG_COMMANDS = (["detect", "F"], ["ukf", "F"], ["smooth", "F"], ["report", "F"], ["demo"], ["simulate", "F"],
                 ["sweep", "C"], ["calibrate", "a.png"], ["plan", "L", "--altitude", "3"],
                 ["landmarks", "print", "--out", "D"])


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    root = tmp_path_factory.mktemp("conv") / "flight"
    write_simulation(simulate(load_sim_config(), seed=3), root)
    return root


@pytest.mark.parametrize("argv", LONG_COMMANDS, ids=lambda a: a[0])
def test_every_long_command_has_no_progress(argv):
    args = build_parser().parse_args(argv + ["--no-progress"])
    assert args.no_progress is True


def test_ukf_results_on_stdout_status_on_stderr(flight, tmp_path, capsys):
    assert main(["ukf", str(flight), "--no-progress", "--no-plots", "--out", str(tmp_path / "u")]) == 0
    cap = capsys.readouterr()
    assert "thesis Table 6.2" in cap.out and "landmark updates" in cap.out
    assert "wrote" not in cap.out and "ukf: wrote" in cap.err


@pytest.mark.parametrize("command", ["ukf", "smooth"])
def test_json_prints_the_summary_json(flight, tmp_path, capsys, command):
    out = tmp_path / command
    assert main([command, str(flight), "--no-progress", "--no-plots", "--out", str(out), "--json"]) == 0
    cap = capsys.readouterr()
    printed = json.loads(cap.out)                                  # stdout is only the JSON object
    assert printed == json.loads((out / "summary.json").read_text())
    assert printed["frames"] > 0 and "accuracy" in printed
    assert "X-error" in cap.err                                     # the table moved to stderr


def test_check_and_evaluate_json(flight, tmp_path, capsys):
    assert main(["check", str(flight), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["ok"] is True and d["landmarks"]["count"] == 15 and d["detections"]["rows"] > 0
    assert d["groundtruth"]["orientation"] is True
    assert main(["ukf", str(flight), "--no-progress", "--no-plots", "--out", str(tmp_path / "u")]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(flight / "groundtruth.csv"), str(tmp_path / "u" / "trajectory.tum"), "--json"]) == 0
    e = json.loads(capsys.readouterr().out)
    assert e["pairs"] > 0 and e["ape"]["rmse"] < 0.05


def test_lag_in_batch_mode_is_an_error(flight, capsys):
    assert main(["smooth", str(flight), "--lag", "2", "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--lag" in err[0] and "fixed-lag" in err[0]


def test_closed_pipe_exits_quietly(flight):
    r, w = os.pipe()
    os.close(r)                                                     # the reader is gone before a byte is written
    try:
        p = subprocess.run([sys.executable, "-m", "fgloc", "check", str(flight)], stdout=w,
                           stderr=subprocess.PIPE, timeout=120)
    finally:
        os.close(w)
    assert p.returncode == EXIT_BROKEN_PIPE and p.stderr == b""


def test_ukf_gate_and_warning(flight, tmp_path, capsys):
    fl = read_flight(flight)
    det, changed = reassign_landmark_ids(fl.detections, fl.landmarks.by_id(), 0.1, rng=7)
    bad = tmp_path / "bad"
    shutil.copytree(flight, bad)
    write_detections(det, bad / "detections.csv")
    assert main(["ukf", str(bad), "--no-progress", "--no-plots", "--out", str(tmp_path / "plain")]) == 0
    cap = capsys.readouterr()
    warn = [s for s in cap.err.splitlines() if s.startswith("fgloc: warning:")]
    assert len(warn) == 1 and "inconsistent innovations" in warn[0]
    plain = json.loads((tmp_path / "plain" / "summary.json").read_text())
    assert plain["warnings"] == [warn[0].removeprefix("fgloc: warning: ")] and plain["updates_gated"] == 0
    assert main(["ukf", str(bad), "--no-progress", "--no-plots", "--out", str(tmp_path / "gated"), "--gate"]) == 0
    cap = capsys.readouterr()
    assert "fgloc: warning" not in cap.err and "innovation gate 16.27" in cap.out
    gated = json.loads((tmp_path / "gated" / "summary.json").read_text())
    assert gated["warnings"] == [] and gated["innovation_gate"] == 16.27 and gated["updates_gated"] > 0
    assert gated["accuracy"]["x_cm"] < 1.0 < plain["accuracy"]["x_cm"]
    assert main(["ukf", str(bad), "--no-progress", "--gate-threshold", "-1"]) == 1
    assert "--gate-threshold" in capsys.readouterr().err
    assert main(["ukf", "--gate", str(bad), "--no-progress", "--no-plots", "--out", str(tmp_path / "g2"),
                 "--gate-threshold", "30"]) == 0
    assert json.loads((tmp_path / "g2" / "summary.json").read_text())["innovation_gate"] == 30.0


def test_ukf_preset_by_name(flight, tmp_path, capsys):
    assert main(["ukf", str(flight), "--config", "thesis_as_implemented", "--no-progress", "--no-plots",
                 "--out", str(tmp_path / "impl")]) == 0
    cap = capsys.readouterr()
    assert "thesis defects switched on: attitude_lag_frames, velocity: frame" in cap.out
    s = json.loads((tmp_path / "impl" / "summary.json").read_text())
    assert s["thesis_defects"] == ["attitude_lag_frames"] and s["velocity"] == "frame"
    assert s["accuracy"]["y_cm"] > 1.0                              # centimetres, as Table 6.2
