"""fgloc.models (thesis chapter 4): RAE round trip and continuity across nadir, the analytic
Jacobian against a numerical derivative, why the thesis's eq. 4.26 was replaced, and hand
cases of the motion model (eq. 4.13-4.14) and of Qp / Rm (eq. 4.17-4.20, 4.33-4.34)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fgloc import models as M
from fgloc.frames import euler_zyx_to_matrix, rot_z

SETTINGS = settings(deadline=None, max_examples=60)
vec3 = hnp.arrays(float, 3, elements=st.floats(-50, 50))


def thesis_azimuth(v_B):
    """Eq. 4.26 exactly as printed: alpha = pi/2 - arctan(z_B / -y_B)."""
    return np.pi / 2 - np.arctan(v_B[..., 2] / -v_B[..., 1])


def thesis_elevation(v_B):
    """Eq. 4.27 exactly as printed: beta = arccos(x_B / R) - pi/2."""
    return np.arccos(v_B[..., 0] / np.linalg.norm(v_B, axis=-1)) - np.pi / 2


def numerical_jacobian(f, x, eps=1e-6):
    J = np.zeros((3, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = eps
        J[:, j] = (f(x + d) - f(x - d)) / (2 * eps)
    return J


# --------------------------------------------------------------------------- RAE
@SETTINGS
@given(v=vec3)
def test_cartesian_rae_round_trip(v):
    assume(np.hypot(v[1], v[2]) > 1e-6 * max(1.0, abs(v[0])))    # not on the pole (body x axis)
    rae = M.cartesian_to_rae(v)
    assert np.isclose(rae[0], np.linalg.norm(v))                            # eq. 4.25
    assert -np.pi <= rae[1] <= np.pi and -np.pi / 2 <= rae[2] <= np.pi / 2
    assert np.allclose(M.rae_to_cartesian(rae), v, atol=1e-9 * max(1.0, np.linalg.norm(v)))


@SETTINGS
@given(r=st.floats(0.1, 30), a=st.floats(-np.pi + 1e-6, np.pi - 1e-6), e=st.floats(-1.5, 1.5))
def test_rae_cartesian_round_trip(r, a, e):
    assert np.allclose(M.cartesian_to_rae(M.rae_to_cartesian([r, a, e])), [r, a, e], atol=1e-9)


def test_rae_hand_cases():
    h = 2.0
    assert np.allclose(M.cartesian_to_rae([0.0, 0.0, -h]), [h, 0.0, 0.0])               # nadir: zero angles
    assert np.allclose(M.cartesian_to_rae([0.0, 1.0, -1.0]), [np.sqrt(2), np.pi / 4, 0.0])   # to the left
    assert np.allclose(M.cartesian_to_rae([1.0, 0.0, -1.0]), [np.sqrt(2), 0.0, -np.pi / 4])  # ahead


@SETTINGS
@given(v=vec3)
def test_elevation_equals_thesis_eq_4_27(v):
    assume(np.linalg.norm(v) > 1e-3)
    assert np.isclose(M.cartesian_to_rae(v)[2], thesis_elevation(v), atol=1e-7)


def test_rae_continuous_across_nadir():
    """Tiny moves through the point straight below give tiny changes in every coordinate,
    along lines through nadir in many directions and on a grid around it."""
    h = 2.0
    s = np.linspace(-1e-4, 1e-4, 201)                  # includes exactly 0 (nadir)
    for phi in np.linspace(0, np.pi, 7):
        v = np.stack([s * np.cos(phi), s * np.sin(phi), np.full_like(s, -h)], axis=1)
        rae = M.cartesian_to_rae(v)
        step = np.abs(np.diff(rae, axis=0))
        assert np.max(step[:, 1:]) <= 1.01 * (s[1] - s[0]) / h      # angle steps ~ distance / range
        assert np.max(step[:, 0]) < 1e-8
    g = np.linspace(-1e-3, 1e-3, 21)
    X, Y = np.meshgrid(g, g)
    rae = M.cartesian_to_rae(np.stack([X, Y, np.full_like(X, -h)], axis=-1))
    assert np.max(np.abs(rae[..., 1:])) < 1.01 * np.sqrt(2) * 1e-3 / h


def test_thesis_eq_4_26_jumps_by_pi_at_nadir_and_was_replaced():
    """Eq. 4.26 uses arctan without a quadrant: when y_B changes sign straight below the
    camera its azimuth jumps by pi -- exactly where landmarks are seen.  fgloc's
    atan2(y_B, -z_B) equals the thesis on the y_B > 0 side and stays continuous."""
    h, eps = 2.0, 1e-6
    left, right = np.array([0.0, eps, -h]), np.array([0.0, -eps, -h])
    jump = thesis_azimuth(left) - thesis_azimuth(right)
    assert np.isclose(abs(jump), np.pi, atol=1e-5)
    ours = M.cartesian_to_rae(np.stack([left, right]))[:, 1]
    assert abs(ours[0] - ours[1]) < 1e-6
    # same value as the thesis where the thesis is well defined (y_B > 0, below the camera) ...
    rng = np.random.default_rng(0)
    v = np.stack([rng.uniform(-1, 1, 50), rng.uniform(0.01, 1, 50), rng.uniform(-3, -0.5, 50)], axis=1)
    assert np.allclose(M.cartesian_to_rae(v)[:, 1], thesis_azimuth(v), atol=1e-12)
    # ... and pi away from it on the other side
    v[:, 1] *= -1
    assert np.allclose(M.wrap_angle(thesis_azimuth(v) - M.cartesian_to_rae(v)[:, 1]), -np.pi, atol=1e-12)


@SETTINGS
@given(v=vec3)
def test_rae_jacobian_matches_numerical_derivative(v):
    assume(np.hypot(v[1], v[2]) > 0.1 and np.linalg.norm(v) > 0.2)
    assume(abs(v[1]) > 1e-3 or v[2] < 0)        # off the azimuth branch cut (straight up, y = 0)
    J = M.rae_jacobian(v)
    assert np.allclose(J, numerical_jacobian(M.cartesian_to_rae, v), atol=1e-6, rtol=1e-5)


def test_rae_jacobian_at_nadir_and_batched():
    v = np.array([0.0, 0.0, -2.0])
    assert np.allclose(M.rae_jacobian(v), numerical_jacobian(M.cartesian_to_rae, v), atol=1e-8)
    # hand value at nadir: d range/dz = -1, d az/dy = 1/h, d el/dx = -1/h
    assert np.allclose(M.rae_jacobian(v), [[0, 0, -1], [0, 0.5, 0], [-0.5, 0, 0]])
    vs = np.random.default_rng(2).normal(size=(4, 3)) + [0, 0, -3]
    assert M.rae_jacobian(vs).shape == (4, 3, 3)
    assert np.allclose(M.rae_jacobian(vs)[2], M.rae_jacobian(vs[2]))


def test_measurement_model_hand_case():
    # level body 1 m above L's origin, yaw 0 (body x along X_L); landmark corner 0 at (1, 0, 0)
    x = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.3])
    assert np.allclose(M.measurement_model(x, [1.0, 0.0, 0.0]), [np.sqrt(2), 0.0, -np.pi / 4])
    # yawed by +90 deg: X_L is now to the body's right (-y_B), so the azimuth is -45 deg
    x[3] = np.pi / 2
    assert np.allclose(M.measurement_model(x, [1.0, 0.0, 0.0]), [np.sqrt(2), -np.pi / 4, 0.0])
    # landmark minus body, rotated into B (eq. 4.22-4.23, sign corrected)
    R = euler_zyx_to_matrix(0.1, -0.2, 0.7)
    assert np.allclose(M.landmark_in_body([1, 2, 3], R, [2, 2, 0]), R.T @ np.array([1.0, 0.0, -3.0]))


def test_residuals_wrap_angles():
    d = M.rae_residual(np.array([2.0, 3.1, 0.0]), np.array([1.0, -3.1, 0.0]))
    assert np.allclose(d, [1.0, 6.2 - 2 * np.pi, 0.0])
    s = M.state_residual(np.array([1, 0, 0, 3.1, 0, 0, -3.1]), np.array([0, 0, 0, -3.1, 0, 0, 3.1]))
    assert np.allclose(s, [1, 0, 0, 6.2 - 2 * np.pi, 0, 0, 2 * np.pi - 6.2])


# --------------------------------------------------------------------------- motion, eq. 4.13-4.14
def test_motion_model_hand_case():
    dt = 0.2
    x = np.array([1.0, 2.0, 3.0, 0.5, 0.5, 0.5, np.pi / 2])
    # o_la = 90 deg: north is +X_L; down is -Z_L (eq. 4.13 with the spec's rotation)
    out = M.motion_model(x, v_ned=np.array([1.0, 0.0, 0.5]), rpy_ned=np.array([0.0, 0.0, 0.0]), dt=dt)
    assert np.allclose(out[:3], [1.2, 2.0, 2.9])
    # eq. 4.14: attitude replaced by the autopilot's; level, compass yaw 0 = north = X_L -> yaw 0
    assert np.allclose(out[3:6], [0.0, 0.0, 0.0], atol=1e-12)
    assert out[6] == x[6]                                            # o_la is constant
    # o_la = 0, compass yaw 30 deg: Euler yaw of R_L_B = 90 - 30 deg.  (Eq. 4.14's
    # psi = u_psi - O_LA is this with yaw measured clockwise from Y_L and o_la clockwise;
    # the spec's o_la is counter-clockwise, so here yaw_L = pi/2 - u_psi - o_la.)
    x[6] = 0.0
    out = M.motion_model(x, np.array([0.0, 2.0, 0.0]), np.array([0.0, 0.0, np.radians(30)]), dt)
    assert np.allclose(out[:3], [1.4, 2.0, 3.0])                     # east = +X_L at o_la = 0
    assert np.allclose(out[3:6], [np.radians(60), 0.0, 0.0])
    x[6] = 0.25
    out = M.motion_model(x, np.zeros(3), np.array([0.0, 0.0, np.radians(30)]), dt)
    assert np.isclose(out[3], np.pi / 2 - np.radians(30) - 0.25)


def test_motion_model_broadcasts_over_sigma_points():
    rng = np.random.default_rng(4)
    X = rng.normal(size=(15, 7))
    v, rpy = np.array([0.3, -0.2, 0.1]), np.array([0.05, -0.02, 1.0])
    out = M.motion_model(X, v, rpy, 0.2)
    assert out.shape == (15, 7)
    for i in (0, 7, 14):
        assert np.allclose(out[i], M.motion_model(X[i], v, rpy, 0.2))
        assert np.allclose(out[i, :3], X[i, :3] + 0.2 * (rot_z(X[i, 6]).T @ [v[1], v[0], -v[2]]))


# --------------------------------------------------------------------------- noise
def test_process_noise_hand_values():
    noise = M.ProcessNoise(velocity_sigma=(0.1, 0.2, 0.3), attitude_sigma=(0.01, 0.02, 0.03), o_la_sigma=0.0)
    Q = M.process_noise(noise, 0.2)
    # eq. 4.17: sigma_x = sigma_v * delta = (0.02, 0.04, 0.06); eq. 4.18: squared; eq. 4.20: diagonal
    assert np.allclose(np.diag(Q), [4e-4, 1.6e-3, 3.6e-3, 1e-4, 4e-4, 9e-4, 0.0], rtol=1e-12, atol=0)
    assert np.count_nonzero(Q - np.diag(np.diag(Q))) == 0 and Q.shape == (7, 7)
    assert np.isclose(M.process_noise(noise, 0.1)[0, 0], 1e-4)       # scales with delta^2


def test_measurement_noise_hand_values():
    noise = M.MeasurementNoise(range_c=1.5e-8, azimuth_sigma=0.01, elevation_sigma=0.02)
    Rm = M.measurement_noise(noise, 2.0)
    # eq. 4.33: sigma_R^2 = C R^4 = 1.5e-8 * 16; eq. 4.34: constant angle variances
    assert np.allclose(np.diag(Rm), [2.4e-7, 1e-4, 4e-4], rtol=1e-12, atol=0)
    assert np.count_nonzero(Rm - np.diag(np.diag(Rm))) == 0
    assert np.isclose(M.measurement_noise(noise, 3.0)[0, 0], 1.5e-8 * 81)
    assert M.measurement_noise(noise, 3.0)[1, 1] == Rm[1, 1]


@pytest.mark.parametrize("idx,expected", [(M.IX_POS, slice(0, 3)), (M.IX_ATT, slice(3, 6))])
def test_state_layout(idx, expected):
    assert idx == expected and M.IX_OLA == 6 and M.STATE_DIM == 7
