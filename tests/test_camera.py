"""fgloc.camera against OpenCV's own projections and numerical derivatives."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from fgloc import camera as cam
from fgloc.camera import Lens

K = np.array([[800.0, 0.0, 640.3], [0.0, 790.0, 480.7], [0.0, 0.0, 1.0]])
PLUMB = {
    4: np.array([-0.21, 0.05, 0.001, -0.0007]),
    5: np.array([-0.21, 0.05, 0.001, -0.0007, -0.004]),
    8: np.array([-0.21, 0.05, 0.001, -0.0007, -0.004, 0.02, -0.01, 0.003]),
    12: np.array([-0.21, 0.05, 0.001, -0.0007, -0.004, 0.02, -0.01, 0.003, 0.001, -0.0005, 0.0008, 0.0002]),
}
FISHEYE = np.array([-0.013, 0.021, -0.012, 0.003])


def _points(n=300, seed=0, half_angle=0.6):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-np.tan(half_angle), np.tan(half_angle), (n, 2))
    z = rng.uniform(0.5, 20.0, n)
    return np.c_[xy * z[:, None], z]


@pytest.mark.parametrize("n", sorted(PLUMB))
def test_plumb_bob_matches_cv2_project_points(n):
    P = _points()
    ref, _ = cv2.projectPoints(P.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, PLUMB[n])
    np.testing.assert_allclose(cam.project(P, Lens(K, PLUMB[n])), ref.reshape(-1, 2), atol=1e-8)


def test_equidistant_matches_cv2_fisheye_project_points():
    P = _points(half_angle=1.2)                      # a wide lens: up to 69 degrees off axis
    ref, _ = cv2.fisheye.projectPoints(P.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, FISHEYE)
    np.testing.assert_allclose(cam.project(P, Lens(K, FISHEYE, "equidistant")), ref.reshape(-1, 2), atol=1e-8)


def test_optical_axis_and_no_distortion():
    for lens in (Lens(K, np.zeros(5)), Lens(K, FISHEYE, "equidistant")):
        np.testing.assert_allclose(cam.project([[0.0, 0.0, 3.0]], lens), [[640.3, 480.7]], atol=1e-12)
    P = _points()
    np.testing.assert_allclose(cam.project(P, Lens(K, np.zeros(5))), cam.pinhole_project(P, K), atol=1e-9)
    # equidistant with k = 0 is not the pinhole: x_d = atan(r) / r * x (hand value at r = 1)
    uv = cam.project([[1.0, 0.0, 1.0]], Lens(K, np.zeros(4), "equidistant"))
    np.testing.assert_allclose(uv, [[640.3 + 800.0 * np.pi / 4, 480.7]], atol=1e-9)


LENSES = [Lens(K, PLUMB[n]) for n in sorted(PLUMB)] + [Lens(K, FISHEYE, "equidistant"),
                                                       Lens(K, np.zeros(4), "equidistant")]


@pytest.mark.parametrize("lens", LENSES, ids=lambda l: f"{l.distortion_model}{len(l.dist)}")
def test_project_jacobian_matches_numerical_derivative(lens):
    P = np.r_[_points(50, seed=3), [[0.0, 0.0, 2.0], [1e-9, -1e-9, 1.0]]]   # incl. the optical axis
    J = cam.project_jacobian(P, lens)
    h = 1e-6
    for a in range(3):
        d = np.zeros(3)
        d[a] = h
        num = (cam.project(P + d, lens) - cam.project(P - d, lens)) / (2 * h)
        np.testing.assert_allclose(J[:, :, a], num, rtol=1e-6, atol=1e-4)


@pytest.mark.parametrize("lens", LENSES, ids=lambda l: f"{l.distortion_model}{len(l.dist)}")
def test_undistort_inverts_project(lens):
    P = _points(seed=5)
    uv = cam.project(P, lens)
    np.testing.assert_allclose(cam.undistort_points(uv, lens), P[:, :2] / P[:, 2:], atol=1e-10)
    np.testing.assert_allclose(cam.distort_pixels(cam.undistort_pixels(uv, lens), lens), uv, atol=1e-7)


def test_undistort_matches_cv2():
    P = _points(seed=7)
    lens = Lens(K, PLUMB[5])
    uv = cam.project(P, lens).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
    ref = cv2.undistortPoints(uv, K, PLUMB[5], criteria=crit).reshape(-1, 2)
    np.testing.assert_allclose(cam.undistort_points(uv.reshape(-1, 2), lens), ref, atol=1e-8)
    fish = Lens(K, FISHEYE, "equidistant")
    uv = cam.project(P, fish).reshape(-1, 1, 2)
    ref = cv2.fisheye.undistortPoints(uv, K, FISHEYE).reshape(-1, 2)
    np.testing.assert_allclose(cam.undistort_points(uv.reshape(-1, 2), fish), ref, atol=1e-7)


def test_bad_lens_is_named():
    with pytest.raises(ValueError, match="distortion_model"):
        cam.check_lens(np.zeros(4), "kannala")
    with pytest.raises(ValueError, match="equidistant model takes"):
        cam.check_lens(np.zeros(5), "equidistant")
    with pytest.raises(ValueError, match="tilted"):
        cam.check_lens(np.r_[np.zeros(12), 0.1, 0.0], "plumb_bob")


def test_distortion_jacobian_is_the_derivative_of_distortion():
    xy = np.random.default_rng(2).uniform(-0.7, 0.7, (40, 2))
    for lens in LENSES:
        J = cam.distortion_jacobian(xy, lens.dist, lens.distortion_model)
        h = 1e-7
        for a in range(2):
            d = np.zeros(2)
            d[a] = h
            num = (cam.distort_normalised(xy + d, lens.dist, lens.distortion_model)
                   - cam.distort_normalised(xy - d, lens.dist, lens.distortion_model)) / (2 * h)
            np.testing.assert_allclose(J[:, :, a], num, atol=1e-7)


def test_agrees_with_gtsam_calibrations():
    """GTSAM's Cal3DS2 (k1, k2, p1, p2) and Cal3Fisheye (k1..k4) model the same lenses."""
    import gtsam

    P = _points(40, seed=9, half_angle=1.0)
    fish = Lens(K, FISHEYE, "equidistant")
    cal = gtsam.Cal3Fisheye(K[0, 0], K[1, 1], 0.0, K[0, 2], K[1, 2], *FISHEYE)
    ref = np.array([cal.uncalibrate(np.array([x / z, y / z])) for x, y, z in P])
    np.testing.assert_allclose(cam.project(P, fish), ref, atol=1e-8)
    plumb = Lens(K, PLUMB[4])
    cal = gtsam.Cal3DS2(K[0, 0], K[1, 1], 0.0, K[0, 2], K[1, 2], *PLUMB[4])
    P = _points(40, seed=9)
    ref = np.array([cal.uncalibrate(np.array([x / z, y / z])) for x, y, z in P])
    np.testing.assert_allclose(cam.project(P, plumb), ref, atol=1e-8)


@pytest.mark.parametrize("dist", [[-0.03, 0.02, 0.001, -0.0005, 0.003],
                                  [-0.03, 0.02, 0.001, -0.0005, 0.003, 0.01, -0.004, 0.002]])
def test_lens_jacobian_against_central_differences(dist):
    """d pixels / d [fx, fy, cx, cy, k1, k2, p1, p2] of project_with_jacobians, the other
    coefficients (k3, the rational k4-k6) held; pixels and point Jacobian as project's."""
    from fgloc.camera import Lens, intrinsics_vector, project, project_jacobian, project_with_jacobians, with_intrinsics
    K = np.array([[2571.4, 0.4, 1296.0], [0.0, 2565.0, 972.0], [0.0, 0.0, 1.0]])
    lens = Lens(K, dist)
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(-1, 1, 15), rng.uniform(-0.8, 0.8, 15), rng.uniform(2, 4, 15)])
    uv, J, H = project_with_jacobians(X, lens, intrinsics=True)
    np.testing.assert_allclose(uv, project(X, lens), atol=1e-12)
    np.testing.assert_allclose(J, project_jacobian(X, lens), atol=1e-12)
    k0 = intrinsics_vector(lens)
    for j in range(8):
        h = 1e-4 if j < 4 else 1e-7
        up = project(X, with_intrinsics(lens, k0 + h * np.eye(8)[j]))
        um = project(X, with_intrinsics(lens, k0 - h * np.eye(8)[j]))
        np.testing.assert_allclose(H[:, :, j], (up - um) / (2 * h), rtol=1e-6, atol=1e-5)
