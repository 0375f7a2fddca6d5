"""Simulated sensors: the whole-sheet visibility rule on hand-built poses, PnP measurements
against hand-computed vectors, telemetry noise."""
from __future__ import annotations

import numpy as np
import pytest

from fgloc.frames import rot_x, rot_y, rot_z
from fgloc.sim import SimConfig, make_camera
from fgloc.sim.layouts import make_layout, sheet_outline_L, staggered_positions
from fgloc.sim.sensors import measure_landmark, sheet_visible, simulate_telemetry, telemetry_times, visible_landmarks

CFG = SimConfig()
CAM = make_camera(CFG.camera)
ONE = make_layout(CFG.layout.__class__(n_landmarks=1))  # landmark 0 at the origin, yaw 0
H = 3.0
# With R_L_B = I (body x along X_L, z up) the thesis mounting gives X_C = Y_L, Y_C = X_L,
# Z_C = -Z_L: image u grows with Y_L, v with X_L.  The image spans u in [-0.5, 2591.5]; the
# pinhole ray through u = 2591.5 meets the ground (H below) at Y_L - p_y = H (2591.5 - 1296) / f.
F = 3.6e-3 / 1.4e-6
EDGE_Y = H * (2592 - 0.5 - 1296.0) / F
SHEET_TOP_Y = 0.29            # the sheet's far edge (up the sheet) from corner 0, spec section 3


def test_sheet_outline_spec_geometry():
    # spec section 3: corner 0 is 8.5 + 70 mm from the sheet's left edge and 420 - (10 + 280) mm
    # above its bottom edge; the sheet is 297 x 420 mm
    out = sheet_outline_L(ONE, 0)
    np.testing.assert_allclose(out[:, 0].min(), -0.0785)
    np.testing.assert_allclose(out[:, 0].max(), 0.297 - 0.0785)
    np.testing.assert_allclose(out[:, 1].min(), -0.130)
    np.testing.assert_allclose(out[:, 1].max(), 0.290)
    np.testing.assert_allclose(out[:, 2], 0.0)


def test_thesis_layout_positions():
    p = staggered_positions(15)
    np.testing.assert_allclose(p[[0, 2, 14]], [[0, 0, 0], [0, 1, 0], [0, 7, 0]])
    np.testing.assert_allclose(p[[1, 3, 13]], [[1, 0.5, 0], [1, 1.5, 0], [1, 6.5, 0]])


@pytest.mark.parametrize("inside, expected", [(+0.005, True), (-0.005, False)])
def test_sheet_partly_out_of_view_is_not_measured(inside, expected):
    """Shift the camera so the sheet's far edge lies 5 mm inside / outside the image edge:
    the board's 12 corners are in view both times, only the whole sheet decides."""
    p_L = np.array([0.07, SHEET_TOP_Y - EDGE_Y + inside, H])
    R = np.eye(3)
    assert sheet_visible(CAM, ONE, 0, R, p_L) is expected
    # the board's corners are well inside the image in both cases
    m = measure_landmark(CAM, ONE, 0, R, p_L, pixel_sigma=0.0)
    assert m is not None and np.all(m.corners_px_true[:, 0] < 2592 - 50)
    assert list(visible_landmarks(CAM, ONE, R, p_L)) == ([0] if expected else [])


def test_sheet_straight_below_visible_and_behind_not():
    p_L = np.array([0.07, 0.08, H])
    assert sheet_visible(CAM, ONE, 0, np.eye(3), p_L)
    # upside down (camera looking up): the sheet is behind the camera; a pinhole projection
    # ignoring depth would put it right in the image centre
    assert not sheet_visible(CAM, ONE, 0, rot_x(np.pi), p_L)
    # below the ground plane looking down: behind too
    assert not sheet_visible(CAM, ONE, 0, np.eye(3), p_L * [1, 1, -1])
    # tilted 30 deg: the sheet leaves the 41 deg field of view along v (X_L)
    assert not sheet_visible(CAM, ONE, 0, rot_y(np.radians(30)), p_L)
    assert sheet_visible(CAM, ONE, 0, rot_y(np.radians(3)), p_L)


def test_noise_free_measurement_equals_hand_computed_vector():
    """R_L_B = I at (px, py, H): corner 0 (the origin) is at v_B = (-px, -py, -H), so
    p_C = (y_B, x_B, -z_B) = (-py, -px, H)."""
    px, py = 0.1, -0.05
    m = measure_landmark(CAM, ONE, 0, np.eye(3), np.array([px, py, H]), pixel_sigma=0.0)
    np.testing.assert_allclose(m.p_C_true, [-py, -px, H], atol=1e-15)
    np.testing.assert_allclose(m.p_C, [-py, -px, H], atol=1e-6)
    # and with a yaw and roll: the PnP vector still equals the geometry
    R = rot_z(0.7) @ rot_x(0.05)
    lm = make_layout(CFG.layout)
    m = measure_landmark(CAM, lm, 4, R, np.array([0.3, 1.9, 2.5]), pixel_sigma=0.0)
    expect_B = R.T @ (lm.by_id()[4].position - [0.3, 1.9, 2.5])
    np.testing.assert_allclose(m.p_C, [expect_B[1], expect_B[0], -expect_B[2]], atol=1e-6)


def test_pixel_noise_statistics():
    rng = np.random.default_rng(5)
    p_L = np.array([0.07, 0.08, H])
    d = np.stack([measure_landmark(CAM, ONE, 0, np.eye(3), p_L, 0.5, rng).corners_px
                  - measure_landmark(CAM, ONE, 0, np.eye(3), p_L, 0.0).corners_px for _ in range(200)])
    assert d.std() == pytest.approx(0.5, rel=0.05)
    assert abs(d.mean()) < 0.5 * 4 / np.sqrt(d.size)


def test_telemetry_times_not_aligned_and_covering():
    t = telemetry_times(0.0, 10.0, 10.0, 0.437)
    assert t[0] == pytest.approx(-0.437) and t[-1] >= 10.0
    np.testing.assert_allclose(np.diff(t), 0.1, atol=1e-9)
    frames = np.arange(0, 10.0 + 1e-9, 0.2)
    assert np.min(np.abs(frames[:, None] - t[None, :])) > 0.01


def test_telemetry_noise_statistics():
    n = 4000
    t = np.arange(n) * 0.1
    v_L = np.tile([0.3, -0.2, 0.1], (n, 1))
    R = np.broadcast_to(rot_z(0.4) @ rot_x(0.02), (n, 3, 3))
    clean = simulate_telemetry(t, v_L, R, 0.3, CFG.telemetry.__class__(velocity_sigma=(0, 0, 0),
                                                                        attitude_sigma=(0, 0, 0)), rng=0)
    noisy = simulate_telemetry(t, v_L, R, 0.3, CFG.telemetry, rng=1)
    dv = noisy.v_ned - clean.v_ned
    da = noisy.rpy - clean.rpy
    np.testing.assert_allclose(dv.std(axis=0), CFG.telemetry.velocity_sigma, rtol=0.06)
    np.testing.assert_allclose(da.std(axis=0), CFG.telemetry.attitude_sigma, rtol=0.06)
    assert np.all(np.abs(dv.mean(axis=0)) < 4 * np.array(CFG.telemetry.velocity_sigma) / np.sqrt(n))
    assert np.all(np.abs(da.mean(axis=0)) < 4 * np.array(CFG.telemetry.attitude_sigma) / np.sqrt(n))
    # noise independent between axes
    c = np.corrcoef(np.column_stack([dv, da]).T)
    assert np.abs(c - np.eye(6)).max() < 0.1
    # the clean telemetry is the truth: NED velocity of v_L at o_la = 0.3 (v_ENU = Rz(o_la) v_L)
    v_enu = rot_z(0.3) @ v_L[0]
    np.testing.assert_allclose(clean.v_ned[0], [v_enu[1], v_enu[0], -v_enu[2]], atol=1e-12)
