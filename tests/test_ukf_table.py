"""The thesis Table 6.2 form against hand-computed errors."""
import json

import numpy as np
import pytest

from fgloc.evaluation.table import THESIS_TABLE_6_2, accuracy, format_table
from fgloc.flight import GroundTruth
from fgloc.frames import euler_zyx_to_matrix, matrix_to_quat
from fgloc.trajectory import Trajectory


def _case(sigma=0.005, with_q=True):
    n = 10
    t = np.arange(n) * 0.2
    p_true = np.stack([np.linspace(0, 1, n), np.linspace(2, 3, n), np.full(n, 3.0)], -1)
    yaw_t = np.linspace(0.0, 0.5, n)
    R_true = euler_zyx_to_matrix(np.zeros(n), np.zeros(n), yaw_t)
    p_est = p_true + np.array([0.01, -0.02, 0.03])
    p_est[:2] += 1.0                                            # frames without landmarks: excluded
    R_est = euler_zyx_to_matrix(np.full(n, np.radians(0.3)), np.full(n, np.radians(-0.2)), yaw_t + np.radians(0.1))
    lm = np.array([0, 0] + [3] * (n - 2))
    traj = Trajectory(t=t, p_L=p_est, R_L_B=R_est, position_cov=np.tile(np.eye(3) * sigma**2, (n, 1, 1)),
                      attitude_sigma=np.full((n, 3), 0.01), o_la=0.3, o_la_sigma=0.001, landmarks_in_view=lm,
                      estimator="ukf")
    gt = GroundTruth(t=t, p_L=p_true, q_L_B=matrix_to_quat(R_true) if with_q else None)
    return traj, gt


def test_hand_computed_errors():
    traj, gt = _case()
    a = accuracy(traj, gt)
    assert (a["x_cm"], a["y_cm"], a["z_cm"]) == pytest.approx((1.0, 2.0, 3.0), abs=1e-9)
    # Z-Y-X Euler of Rz(yaw + 0.1 deg) Ry(-0.2 deg) Rx(0.3 deg) against Rz(yaw): exactly these angles
    assert (a["yaw_deg"], a["pitch_deg"], a["roll_deg"]) == pytest.approx((0.1, 0.2, 0.3), abs=1e-9)
    assert a["frames_evaluated"] == 10 and a["frames_with_landmarks_evaluated"] == 8
    assert a["share_inside_3sigma_xyz"] == [1.0, 0.0, 0.0]      # 3 sigma = 1.5 cm
    json.dumps(a, allow_nan=False)


def test_without_groundtruth_attitude_and_table_text():
    traj, gt = _case(with_q=False)
    a = accuracy(traj, gt)
    assert a["yaw_deg"] is None and a["x_cm"] == pytest.approx(1.0)
    text = format_table({"ukf": a})
    lines = text.splitlines()
    assert lines[0].split()[0] == "estimator" and "X-error" in lines[0] and "Roll error" in lines[0]
    thesis = next(line for line in lines if line.startswith("thesis Table 6.2"))
    assert "2.100 cm" in thesis and "4.600 cm" in thesis and "5.000 cm" in thesis
    assert "0.150 deg" in thesis and "0.230 deg" in thesis and "0.190 deg" in thesis
    ukf = next(line for line in lines if line.startswith("ukf"))
    assert "1.000 cm" in ukf and "3.000 cm" in ukf and ukf.count("n/a") == 3
    assert THESIS_TABLE_6_2 == {"x_cm": 2.1, "y_cm": 4.6, "z_cm": 5.0, "yaw_deg": 0.15, "pitch_deg": 0.23, "roll_deg": 0.19}


def test_no_overlap_gives_nulls():
    traj, gt = _case()
    far = GroundTruth(t=gt.t + 100.0, p_L=gt.p_L, q_L_B=gt.q_L_B)
    a = accuracy(traj, far)
    assert a["frames_evaluated"] == 0 and a["x_cm"] is None
