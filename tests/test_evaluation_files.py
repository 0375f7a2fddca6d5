"""Pose-file readers and ``fgloc evaluate`` on spec CSVs, including bad input."""
from __future__ import annotations

import json

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.errors import FlightFormatError
from fgloc.evaluation.trajectory_files import detect_format, read_poses
from fgloc.frames import euler_zyx_to_matrix, matrix_to_quat


def _write_groundtruth(path, t, p, R):
    q = matrix_to_quat(R)
    rows = ["t,x,y,z,qx,qy,qz,qw"] + [",".join(f"{v:.12g}" for v in [ti, *pi, *qi]) for ti, pi, qi in zip(t, p, q)]
    path.write_text("\n".join(rows) + "\n")


def _write_trajectory_csv(path, t, p, rpy, sigma):
    rows = ["t,x,y,z,roll,pitch,yaw,sigma_x,sigma_y,sigma_z,landmarks"]
    rows += [",".join(f"{v:.12g}" for v in [ti, *pi, *ai, *si, 2]) for ti, pi, ai, si in zip(t, p, rpy, sigma)]
    path.write_text("\n".join(rows) + "\n")


def test_spec_csvs_round_trip_and_evaluate(tmp_path, capsys):
    t = np.arange(0.0, 5.0, 0.1)
    p = np.stack([np.cos(t), np.sin(t), 1 + 0.1 * t], 1)
    rpy = np.stack([0.01 * t, -0.02 * t, 0.3 * t], 1)
    R = euler_zyx_to_matrix(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    _write_groundtruth(tmp_path / "groundtruth.csv", t, p, R)
    offset = np.array([0.03, -0.04, 0.0])                      # |offset| = 0.05 m
    _write_trajectory_csv(tmp_path / "trajectory.csv", t, p + offset, rpy, np.full((len(t), 3), 0.02))
    assert detect_format(tmp_path / "groundtruth.csv") == "groundtruth"
    assert detect_format(tmp_path / "trajectory.csv") == "trajectory"
    gt = read_poses(tmp_path / "groundtruth.csv")
    np.testing.assert_allclose(gt.R, R, atol=1e-9)
    rc = main(["evaluate", str(tmp_path / "groundtruth.csv"), str(tmp_path / "trajectory.csv"), "--out", str(tmp_path / "ev")])
    assert rc == 0
    data = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert data["ape_rmse"] == pytest.approx(0.05, abs=1e-9)
    np.testing.assert_allclose(data["mae_xyz"], np.abs(offset), atol=1e-9)
    # x error 0.03 <= 3 * 0.02, y error 0.04 <= 0.06: all inside
    np.testing.assert_allclose(data["share_inside_3sigma_xyz"], [1.0, 1.0, 1.0])
    assert data["ape_rotation_deg"]["max"] < 1e-6
    # SE(3) alignment removes a pure offset
    rc = main(["evaluate", str(tmp_path / "groundtruth.csv"), str(tmp_path / "trajectory.csv"), "--align", "se3"])
    assert rc == 0 and "rmse  0.000000" in capsys.readouterr().out


def test_tum_and_euroc_readers(tmp_path):
    (tmp_path / "a.txt").write_text("# comment\n1.0 1 2 3 0 0 0 1\n2.0 1 2 4 0 0 0.7071067811865476 0.7071067811865476\n")
    a = read_poses(tmp_path / "a.txt")
    assert a.format == "tum" and a.p.tolist() == [[1, 2, 3], [1, 2, 4]]
    np.testing.assert_allclose(a.R[1] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # EuRoC: ns stamps and the quaternion w first
    (tmp_path / "b.csv").write_text("#timestamp, x, y, z, qw, qx, qy, qz\n"
                                    "1403715524907143168,1,2,3,0.7071067811865476,0,0,0.7071067811865476\n")
    b = read_poses(tmp_path / "b.csv")
    assert b.format == "euroc" and b.t[0] == pytest.approx(1403715524.907143168)
    np.testing.assert_allclose(b.R[0] @ [1, 0, 0], [0, 1, 0], atol=1e-12)


@pytest.mark.parametrize("text, match", [
    ("1.0 1 2 3 0 0 0 1\n0.5 1 2 3 0 0 0 1\n", "line 2: t = 0.5 is before 1.0 on line 1"),
    ("1.0 1 2 3 0 0 0 1\n2.0 1 2 nan 0 0 0 1\n", "line 2: expected a finite number, got 'nan'"),
    ("1.0 1 2 3 0 0 0 1\n2.0 1 2 x 0 0 0 1\n", "line 2: expected a finite number"),
    ("1.0 1 2 3 0 0 0\n", "line 1: expected 8 numbers"),
    ("1.0 1 2 3 0 0 0 0\n", "line 1: quaternion norm 0"),
    ("", "empty"),
])
def test_bad_pose_files_name_the_line(tmp_path, text, match):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(FlightFormatError, match=match):
        read_poses(f)


def test_cli_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "gt.csv").write_text("t,x,y\n0,0,0\n")
    (tmp_path / "est.txt").write_text("100.0 1 2 3 0 0 0 1\n101.0 1 2 3 0 0 0 1\n")
    assert main(["evaluate", str(tmp_path / "gt.csv"), str(tmp_path / "est.txt")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "lacks column(s) z" in err
    (tmp_path / "gt.txt").write_text("0.0 1 2 3 0 0 0 1\n1.0 1 2 3 0 0 0 1\n")
    assert main(["evaluate", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt")]) == 1
    assert "within 0.01 s" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path / "missing.txt"), str(tmp_path / "est.txt")]) == 1
    assert "file not found" in capsys.readouterr().err


def test_shipped_evaluation_config_equals_defaults(tmp_path):
    from fgloc.errors import ConfigError
    from fgloc.evaluation.settings import EvaluationConfig, load_evaluation_config
    assert load_evaluation_config() == EvaluationConfig()
    (tmp_path / "e.yaml").write_text("max_dt: 0.02\nalign: sideways\n")
    with pytest.raises(ConfigError, match="align"):
        load_evaluation_config(tmp_path / "e.yaml")
    (tmp_path / "f.yaml").write_text("max_dtt: 0.02\n")
    with pytest.raises(ConfigError, match="max_dtt"):
        load_evaluation_config(tmp_path / "f.yaml")
