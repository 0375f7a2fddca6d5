"""The Table 6.2 figures (``fgloc ukf`` / ``fgloc demo``) associate ground truth with the same
tolerance as the report: ``flight_max_dt`` of configs/evaluation.yaml, not a number of its
own."""
import numpy as np
import pytest

from fgloc.evaluation.settings import load_evaluation_config
from fgloc.evaluation.table import accuracy
from fgloc.flight import GroundTruth
from fgloc.trajectory import Trajectory


def _case(gt_spacing):
    """Frames every 0.2 s at x = t; ground truth every ``gt_spacing`` s, offset so no sample
    coincides with a frame; the estimate is the truth + 1 cm in x."""
    n = 8
    t = 10.0 + np.arange(n) * 0.2
    traj = Trajectory(t=t, p_L=np.stack([t + 0.01, np.zeros(n), np.full(n, 2.0)], -1),
                      R_L_B=np.tile(np.eye(3), (n, 1, 1)), position_cov=np.tile(np.eye(3) * 1e-4, (n, 1, 1)),
                      attitude_sigma=np.full((n, 3), 0.01), o_la=0.0, o_la_sigma=0.001,
                      landmarks_in_view=np.full(n, 3), estimator="ukf")
    t_gt = np.arange(t[0] - 1.0, t[-1] + 1.0, gt_spacing) + 0.5 * gt_spacing * 0.37
    gt = GroundTruth(t=t_gt, p_L=np.stack([t_gt, np.zeros_like(t_gt), np.full_like(t_gt, 2.0)], -1), q_L_B=None)
    return traj, gt


def test_tolerance_is_the_configured_flight_max_dt():
    tol = load_evaluation_config().flight_max_dt
    traj, gt = _case(0.9 * tol)              # bracketing samples closer than the tolerance
    a = accuracy(traj, gt)
    assert a["frames_evaluated"] == 8 and a["x_cm"] == pytest.approx(1.0, abs=1e-9)   # linear truth: exact
    traj, gt = _case(2.2 * tol)              # too sparse: no frame is evaluated
    assert accuracy(traj, gt)["frames_evaluated"] == 0
    assert accuracy(traj, gt, max_dt=3 * tol)["frames_evaluated"] == 8
