"""One headline figure everywhere: ``fgloc smooth``, ``fgloc ukf``, ``fgloc evaluate`` and the
API print the 3-D RMSE over the frames with landmarks in view (named, with its frame count)
and, beside it, the all-frames figure; both recomputed here from the files with numpy."""
from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.evaluation.metrics import format_headline, headline

LINE = re.compile(r"3-D RMSE over the (\d+) frames with landmarks in view: ([\d.]+) mm "
                  r"\(over all (\d+) frames: ([\d.]+) mm\)")


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    from fgloc.sim import load_sim_config, simulate, write_simulation

    cfg = load_sim_config()
    cfg = replace(cfg, duration=16.0)
    root = tmp_path_factory.mktemp("headline") / "flight"
    write_simulation(simulate(cfg, seed=3), root)
    return root


def _independent(root, estimator):
    """(with-landmarks RMSE, n, all-frames RMSE, n) in mm from the two CSV files alone."""
    gt = np.genfromtxt(root / "groundtruth.csv", delimiter=",", names=True)
    tr = np.genfromtxt(root / "out" / estimator / "trajectory.csv", delimiter=",", names=True)
    i = np.searchsorted(gt["t"], tr["t"])
    assert np.allclose(gt["t"][i], tr["t"], atol=1e-9)           # the simulator's truth is at the frame times
    e = np.sqrt((tr["x"] - gt["x"][i]) ** 2 + (tr["y"] - gt["y"][i]) ** 2 + (tr["z"] - gt["z"][i]) ** 2)
    vis = tr["landmarks_in_view"] > 0
    return 1000 * np.sqrt(np.mean(e[vis] ** 2)), int(vis.sum()), 1000 * np.sqrt(np.mean(e ** 2)), len(e)


def _parse(text):
    m = LINE.search(text)
    assert m, text
    return float(m.group(2)), int(m.group(1)), float(m.group(4)), int(m.group(3))


@pytest.mark.parametrize("command,estimator", [("smooth", "smoother-batch"), ("ukf", "ukf")])
def test_estimators_and_evaluate_print_the_same_headline(flight, capsys, command, estimator):
    assert main([command, str(flight), "--no-progress", "--no-plots"]) == 0
    printed = _parse(capsys.readouterr().out)
    want = _independent(flight, estimator)
    assert printed[1] == want[1] and printed[3] == want[3] and want[1] < want[3]
    assert printed[0] == pytest.approx(want[0], abs=0.006) and printed[2] == pytest.approx(want[2], abs=0.006)
    assert printed[0] < printed[2]                                # the climb is where the error is
    summary = json.loads((flight / "out" / estimator / "summary.json").read_text())
    h = summary["accuracy"]["headline"]
    assert 1000 * h["rmse_3d_with_landmarks"] == pytest.approx(want[0], rel=1e-9)

    for est in ("trajectory.tum", "trajectory.csv"):              # the .tum finds its trajectory.csv
        assert main(["evaluate", str(flight / "groundtruth.csv"), str(flight / "out" / estimator / est)]) == 0
        out = capsys.readouterr().out
        assert _parse(out) == pytest.approx(printed, abs=0.006)
        assert f"{want[1]} pairs over frames with landmarks in view" in out
        rmse = float(re.search(r"rmse\s+([\d.]+)", out).group(1))
        assert 1000 * rmse == pytest.approx(want[0], abs=0.001)   # the default: frames with landmarks
    assert main(["evaluate", str(flight / "groundtruth.csv"), str(flight / "out" / estimator / "trajectory.tum"),
                 "--frames", "all", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["frames"] == "all" and data["pairs"] == want[3]
    assert 1000 * data["ape_rmse"] == pytest.approx(want[2], abs=0.001)
    assert 1000 * data["headline"]["rmse_3d_with_landmarks"] == pytest.approx(want[0], abs=0.001)


def test_evaluate_of_a_file_that_says_nothing_of_landmarks_uses_all_frames_and_says_so(flight, tmp_path, capsys):
    assert main(["smooth", str(flight), "--no-progress", "--no-plots"]) == 0
    capsys.readouterr()
    lone = tmp_path / "estimate.tum"
    lone.write_text((flight / "out" / "smoother-batch" / "trajectory.tum").read_text())
    assert main(["evaluate", str(flight / "groundtruth.csv"), str(lone)]) == 0
    out = capsys.readouterr().out
    assert "the estimate does not say which had landmarks in view" in out
    assert re.search(r"3-D RMSE over all frames \(\d+\): [\d.]+ mm", out)


def test_headline_by_hand():
    h = headline(np.array([0.003, 0.004, 0.1, 0.0]), np.array([True, True, False, False]))
    assert h["rmse_3d_with_landmarks"] == pytest.approx(np.sqrt((9e-6 + 16e-6) / 2))
    assert h["rmse_3d_all_frames"] == pytest.approx(np.sqrt((9e-6 + 16e-6 + 0.01) / 4))
    assert format_headline(h) == ("3-D RMSE over the 2 frames with landmarks in view: 3.54 mm "
                                  "(over all 4 frames: 50.06 mm)")
