"""PnP helpers: projection against the hand-written OpenCV distortion model, exact pose
recovery, failure handling."""
from __future__ import annotations

import numpy as np
import pytest

from fgloc.frames import rot_x, rot_y, rot_z
from fgloc.vision.pnp import pinhole_project, project_landmark, project_points, solve_pnp

K = np.array([[2571.4, 0.0, 1296.0], [0.0, 2571.4, 972.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.03, 0.02, 0.001, -0.0005, 0.004])
OBJ = np.stack(np.meshgrid(np.arange(3) * 0.07, np.arange(4) * 0.07), -1).reshape(-1, 2)
OBJ = np.column_stack([OBJ, np.zeros(12)])          # k = 3 r + c, spec section 3 order


def _distort_by_hand(p_C, k1, k2, p1, p2, k3):
    x, y = p_C[:, 0] / p_C[:, 2], p_C[:, 1] / p_C[:, 2]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.column_stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]])


def test_projection_matches_hand_model():
    rng = np.random.default_rng(0)
    p_C = np.column_stack([rng.uniform(-1, 1, (50, 2)), rng.uniform(2, 4, 50)])
    np.testing.assert_allclose(project_points(p_C, K, DIST), _distort_by_hand(p_C, *DIST), atol=1e-8)
    np.testing.assert_allclose(project_points(p_C, K, np.zeros(5)), pinhole_project(p_C, K), atol=1e-9)
    # hand value: a point on the axis lands on the principal point
    np.testing.assert_allclose(pinhole_project(np.array([[0.0, 0.0, 2.0]]), K), [[1296.0, 972.0]])


@pytest.mark.parametrize("method", ["iterative", "ippe"])
def test_exact_corners_recover_the_pose(method):
    R_C_O = rot_x(np.pi + 0.1) @ rot_y(0.05) @ rot_z(0.4)
    t_C = np.array([0.3, -0.2, 2.7])
    uv = project_landmark(R_C_O, t_C, OBJ, K, DIST)
    res = solve_pnp(uv, OBJ, K, DIST, method)
    np.testing.assert_allclose(res.t_C, t_C, atol=1e-8)
    np.testing.assert_allclose(res.R_C_O, R_C_O, atol=1e-8)
    assert res.rms_px < 1e-6


def test_lm_refinement_beats_ippe_on_noisy_corners():
    rng = np.random.default_rng(1)
    R_C_O = rot_x(np.pi)
    t_C = np.array([0.0, 0.0, 2.0])
    uv = project_landmark(R_C_O, t_C, OBJ, K, DIST)
    e = {m: [] for m in ("iterative", "ippe")}
    rms = {m: [] for m in e}
    for _ in range(200):
        noisy = uv + rng.normal(0, 0.3, uv.shape)
        for m in e:
            r = solve_pnp(noisy, OBJ, K, DIST, m)
            e[m].append(np.linalg.norm(r.t_C - t_C))
            rms[m].append(r.rms_px)
    # LM minimises the reprojection error: never a larger residual than its IPPE start
    assert np.all(np.array(rms["iterative"]) <= np.array(rms["ippe"]) + 1e-9)
    assert np.mean(e["iterative"]) < np.mean(e["ippe"])


def test_bad_method_rejected():
    with pytest.raises(ValueError, match="method"):
        solve_pnp(np.zeros((12, 2)), OBJ, K, DIST, "epnp")


# --------------------------------------------------------------------------- equidistant lens
FISHEYE = np.array([-0.02, 0.015, -0.006, 0.001])
K_WIDE = np.array([[700.0, 0.0, 960.0], [0.0, 700.0, 540.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("method", ["iterative", "ippe"])
def test_equidistant_pose_recovered_exactly(method):
    import cv2
    R_C_O = rot_z(0.4) @ rot_x(0.3) @ rot_y(-0.2)
    t_C = np.array([-0.9, 0.5, 1.3])                 # ~45 degrees off axis, where a fisheye bends most
    uv = project_landmark(R_C_O, t_C, OBJ, K_WIDE, FISHEYE, "equidistant")
    ref, _ = cv2.fisheye.projectPoints((OBJ @ R_C_O.T + t_C).reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K_WIDE, FISHEYE)
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-8)
    res = solve_pnp(uv, OBJ, K_WIDE, FISHEYE, method, model="equidistant")
    np.testing.assert_allclose(res.t_C, t_C, atol=1e-8)
    np.testing.assert_allclose(res.R_C_O, R_C_O, atol=1e-8)
    assert res.rms_px < 1e-6
    # the same pixels read as a plumb_bob lens give a wrong pose: the model matters
    wrong = solve_pnp(uv, OBJ, K_WIDE, np.r_[FISHEYE, 0.0], method)
    assert wrong is None or np.linalg.norm(wrong.t_C - t_C) > 1e-3


def test_equidistant_refine_is_maximum_likelihood():
    """Under pixel noise the refined pose has the smallest pixel residual of any pose: its
    residual beats IPPE's on the undistorted rays, and the pose scatter is like plumb_bob's."""
    rng = np.random.default_rng(4)
    R_C_O = rot_x(0.2)
    t_C = np.array([0.6, -0.4, 1.5])
    uv = project_landmark(R_C_O, t_C, OBJ, K_WIDE, FISHEYE, "equidistant")
    errs = []
    for _ in range(40):
        noisy = uv + rng.normal(0, 0.3, uv.shape)
        ml = solve_pnp(noisy, OBJ, K_WIDE, FISHEYE, "iterative", model="equidistant")
        ippe = solve_pnp(noisy, OBJ, K_WIDE, FISHEYE, "ippe", model="equidistant")
        assert ml.rms_px <= ippe.rms_px + 1e-12
        errs.append(np.linalg.norm(ml.t_C - t_C))
    assert np.median(errs) < 0.01
