"""Flight paths: exact derivatives, smoothness (no acceleration jumps or kinks), attitude
from acceleration, and the thesis flight's shape (section 6.4)."""
from __future__ import annotations

import numpy as np
import pytest

from fgloc.frames import matrix_to_euler_zyx
from fgloc.sim import SimConfig
from fgloc.sim.layouts import make_layout
from fgloc.sim.trajectories import GRAVITY, attitude_from_acceleration, make_path, ramp_jet, step_jet

KINDS = ("snake", "lawnmower", "hover")


def _path(kind="snake", **kw):
    cfg = SimConfig().replace(trajectory__kind=kind, **{f"trajectory__{k}": v for k, v in kw.items()})
    return make_path(cfg.trajectory, make_layout(cfg.layout)), cfg


def test_step_and_ramp_primitives_hand_values():
    t = np.array([-1.0, 0.0, 0.5, 1.0, 2.0])
    s = step_jet(t, 0.0, 1.0, 2.0)
    np.testing.assert_allclose(s[0], [0.0, 0.0, 1.0, 2.0, 2.0])        # S(1/2) = 1/2
    np.testing.assert_allclose(s[1], [0.0, 0.0, 2.0 * 140 / 64, 0.0, 0.0])  # S'(1/2) = 140/64
    np.testing.assert_allclose(s[2:, [0, 1, 3, 4]], 0.0, atol=1e-12)    # C3 at both ends
    r = ramp_jet(t, 0.0, 2.0, 1.0)                                      # speed 0 -> 1 m/s over 2 s
    np.testing.assert_allclose(r[1], [0.0, 0.0, 35 / 4**4 - 84 / 4**5 + 70 / 4**6 - 20 / 4**7, 0.5, 1.0])
    np.testing.assert_allclose(r[0][-1], 1.0)                          # 1/2 * V * T after the ramp


@pytest.mark.parametrize("kind", KINDS)
def test_jets_match_numerical_derivatives(kind):
    path, _ = _path(kind)
    t = np.linspace(0.0, path.duration, 4001)
    h = 1e-4
    j = path.jets(t)
    for order, atol in ((0, 2e-6), (1, 2e-6), (2, 1e-4)):
        # the jerk is continuous but its rate (snap) may step where a segment starts, so a
        # central difference there is off by up to snap_step * h / 2 (~1e-4)
        num = (path.jets(t + h)[order] - path.jets(t - h)[order]) / (2 * h)
        np.testing.assert_allclose(j[order + 1], num, atol=atol)


@pytest.mark.parametrize("kind", KINDS)
def test_no_acceleration_jump_or_kink(kind):
    """Sampled densely, acceleration and its rate change by at most what a bounded jerk
    (snap) allows: a jump would show as one big step, a kink as a step in the jerk."""
    path, _ = _path(kind)
    dt = 1e-3
    t = np.arange(0.0, path.duration, dt)
    s = path.state(t)
    da = np.abs(np.diff(s.a_L, axis=0)).max()
    dj = np.abs(np.diff(s.jerk_L, axis=0)).max()
    assert da <= np.abs(s.jerk_L).max() * dt * 1.01 + 1e-12
    # the jerk's own steps are O(dt): bounded snap (no kink in acceleration)
    assert dj < 20.0 * dt
    # attitude never flips: consecutive rotations at 1 ms differ by well under 0.01 rad
    R = s.R_L_B
    ang = np.arccos(np.clip((np.einsum("nij,nij->n", R[1:], R[:-1]) - 1) / 2, -1, 1))
    assert ang.max() < 1e-2


def test_attitude_follows_acceleration_and_heading():
    path, _ = _path("snake")
    t = np.linspace(0.0, path.duration, 500)
    s = path.state(t)
    R = s.R_L_B
    np.testing.assert_allclose(np.einsum("nij,nik->njk", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    thrust = s.a_L + [0.0, 0.0, GRAVITY]
    np.testing.assert_allclose(R[:, :, 2], thrust / np.linalg.norm(thrust, axis=1, keepdims=True), atol=1e-12)
    # in cruise the body x axis points along the horizontal velocity (within the regulariser)
    fast = np.linalg.norm(s.v_L[:, :2], axis=1) > 0.45
    assert fast.sum() > 100
    x_h = R[fast, :2, 0] / np.linalg.norm(R[fast, :2, 0], axis=1, keepdims=True)
    v_h = s.v_L[fast, :2] / np.linalg.norm(s.v_L[fast, :2], axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip(np.sum(x_h * v_h, axis=1), -1, 1))).max() < 8.0


def test_attitude_from_acceleration_hand_case():
    # accelerating forward along +X_L at 1 m/s^2 with heading 0: nose down by atan(a/g),
    # i.e. a positive pitch of R_L_B about +y (FLU: y left) tilts x down
    R = attitude_from_acceleration(np.array([[1.0, 0.0, 0.0]]), np.array([0.0]))
    roll, pitch, yaw = matrix_to_euler_zyx(R)
    assert roll[0] == pytest.approx(0.0, abs=1e-12)
    assert yaw[0] == pytest.approx(0.0, abs=1e-12)
    assert pitch[0] == pytest.approx(np.arctan(1.0 / GRAVITY))
    assert R[0, 2, 0] < 0  # body x points below the horizon


def test_thesis_flight_shape():
    path, cfg = _path("snake")
    t = np.linspace(0.0, path.duration, 2000)
    s = path.state(t)
    lm = make_layout(cfg.layout)
    ys = [m.position[1] for m in lm.landmarks]
    assert s.p_L[0, 2] == pytest.approx(0.3) and s.p_L[:, 2].max() == pytest.approx(3.0)
    # climb to 3 m before flying over the first landmark, then stay at 3 m
    over = (s.p_L[:, 1] >= min(ys)) & (s.p_L[:, 1] <= max(ys))
    np.testing.assert_allclose(s.p_L[over, 2], 3.0, atol=1e-9)
    assert s.p_L[:, 1].min() < min(ys) - 1.0 and s.p_L[:, 1].max() > max(ys) + 1.0
    assert np.all(np.diff(s.p_L[:, 1]) >= -1e-12)                     # always forward
    # a snake: the lateral position crosses the layout's centre line several times
    xc = 0.5 * (s.p_L[:, 0].max() + s.p_L[:, 0].min())
    assert np.sum(np.diff(np.sign(s.p_L[:, 0] - xc)) != 0) >= 3
    assert np.ptp(s.p_L[:, 0]) == pytest.approx(2 * cfg.trajectory.amplitude, rel=0.05)
    # moderate attitudes: roll and pitch under 10 deg
    r, p, _ = matrix_to_euler_zyx(s.R_L_B)
    assert np.degrees(np.abs(r)).max() < 10 and np.degrees(np.abs(p)).max() < 10
