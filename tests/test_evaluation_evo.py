"""``fgloc evaluate`` reproduces evo's APE on the real trajectory pairs in ../shared/data.

Two independent checks: evo's own library on the same files (test-only dependency), and the
figures evo printed, recorded here with the command that made them (evo 1.38.1):

    evo_ape euroc V102_groundtruth.csv V102.txt -a
        max 0.255817  mean 0.081522  median 0.077912  min 0.002620  rmse 0.091727
        sse 6.714263  std 0.042049
    evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt -a
        max 0.034760  mean 0.012024  median 0.011183  min 0.000955  rmse 0.013470
        sse 0.142433  std 0.006071
"""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.evaluation.compare import compare_files

PAIRS = {
    "euroc": ("V102_groundtruth.csv", "V102.txt",
              dict(max=0.255817, mean=0.081522, median=0.077912, min=0.002620, rmse=0.091727, sse=6.714263, std=0.042049)),
    "tum": ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt",
            dict(max=0.034760, mean=0.012024, median=0.011183, min=0.000955, rmse=0.013470, sse=0.142433, std=0.006071)),
}


@pytest.mark.parametrize("kind", sorted(PAIRS))
def test_se3_ape_matches_recorded_evo_output(shared_data, kind):
    ref, est, printed = PAIRS[kind]
    d = shared_data / "trajectories"
    s = compare_files(d / ref, d / est, align="se3").summary
    for key, value in printed.items():
        assert s["ape"][key] == pytest.approx(value, abs=5e-7), key   # evo prints 6 decimals


@pytest.mark.parametrize("kind", sorted(PAIRS))
@pytest.mark.parametrize("mode", ["none", "se3", "sim3"])
def test_ape_matches_evo_library(shared_data, kind, mode):
    from evo.tools import file_interface
    from evo.core import metrics as evo_metrics, sync
    ref_name, est_name, _ = PAIRS[kind]
    d = shared_data / "trajectories"
    ref = (file_interface.read_euroc_csv_trajectory if kind == "euroc" else file_interface.read_tum_trajectory_file)(str(d / ref_name))
    est = file_interface.read_tum_trajectory_file(str(d / est_name))
    ref, est = sync.associate_trajectories(ref, est, max_diff=0.01)
    est = copy.deepcopy(est)
    if mode != "none":
        est.align(ref, correct_scale=(mode == "sim3"))
    ours = compare_files(d / ref_name, d / est_name, align=mode).summary
    assert ours["pairs"] == ref.num_poses
    for relation, key in ((evo_metrics.PoseRelation.translation_part, "ape"),
                          (evo_metrics.PoseRelation.rotation_angle_deg, "ape_rotation_deg")):
        ape = evo_metrics.APE(relation)
        ape.process_data((ref, est))
        evo_stats = ape.get_all_statistics()
        for stat in ("rmse", "mean", "median", "std", "min", "max", "sse"):
            assert ours[key][stat] == pytest.approx(evo_stats[stat], abs=1e-9), (key, stat)


def test_rpe_matches_evo_library(shared_data):
    from evo.tools import file_interface
    from evo.core import metrics as evo_metrics, sync
    d = shared_data / "trajectories"
    ref = file_interface.read_euroc_csv_trajectory(str(d / "V102_groundtruth.csv"))
    est = file_interface.read_tum_trajectory_file(str(d / "V102.txt"))
    ref, est = sync.associate_trajectories(ref, est, max_diff=0.01)
    rpe = evo_metrics.RPE(evo_metrics.PoseRelation.translation_part, delta=1.0, delta_unit=evo_metrics.Unit.meters)
    rpe.process_data((ref, est))
    ours = compare_files(d / "V102_groundtruth.csv", d / "V102.txt").summary["relative"]
    assert ours["translation"]["n"] == len(rpe.error)
    assert ours["translation"]["rmse"] == pytest.approx(rpe.get_statistic(evo_metrics.StatisticsType.rmse), abs=1e-9)


def test_cli_evaluate_writes_json_and_plot(shared_data, tmp_path, capsys):
    d = shared_data / "trajectories"
    rc = main(["evaluate", str(d / "freiburg1_xyz-groundtruth.txt"), str(d / "freiburg1_xyz-rgbdslam.txt"),
               "--align", "se3", "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "rmse  0.013470" in out
    data = json.loads((tmp_path / "evaluation.json").read_text())
    assert data["ape_rmse"] == pytest.approx(0.013470, abs=5e-7)
    png = (tmp_path / "ape.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10000
    assert np.isfinite(data["alignment"]["yaw_rad"])
