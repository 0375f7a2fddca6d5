"""fgloc.frames (spec section 1): round trips and orthonormality as hypothesis properties,
plus hand-computed cases of the conventions."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fgloc import frames as F

SETTINGS = settings(deadline=None, max_examples=60)
angle = st.floats(-np.pi, np.pi)
pitch = st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3)
vec3 = hnp.arrays(float, 3, elements=st.floats(-1e3, 1e3))
quat = hnp.arrays(float, 4, elements=st.floats(-1, 1)).filter(lambda q: np.linalg.norm(q) > 1e-3)


def assert_rotation(R, atol=1e-12):
    R = np.asarray(R)
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=atol)
    assert np.allclose(np.linalg.det(R), 1.0, atol=atol)


def random_rotation(rng):
    q = rng.normal(size=4)
    return F.quat_to_matrix(q / np.linalg.norm(q))


# --------------------------------------------------------------------------- properties
@SETTINGS
@given(r=angle, p=pitch, y=angle)
def test_euler_round_trip_and_orthonormal(r, p, y):
    R = F.euler_zyx_to_matrix(r, p, y)
    assert_rotation(R)
    r2, p2, y2 = F.matrix_to_euler_zyx(R)
    assert np.allclose(F.wrap_angle(np.array([r2 - r, p2 - p, y2 - y])), 0.0, atol=1e-9)
    # Z-Y-X: yaw, then pitch, then roll (eq. 4.7), built by hand from elementary rotations
    assert np.allclose(R, F.rot_z(y) @ F.rot_y(p) @ F.rot_x(r), atol=1e-15)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1))
def test_matrix_euler_matrix_round_trip(seed):
    R = random_rotation(np.random.default_rng(seed))
    assert np.allclose(F.euler_zyx_to_matrix(*F.matrix_to_euler_zyx(R)), R, atol=1e-7)


@SETTINGS
@given(q=quat)
def test_quaternion_round_trips(q):
    R = F.quat_to_matrix(q)
    assert_rotation(R)
    q2 = F.matrix_to_quat(R)
    qn = q / np.linalg.norm(q)
    assert q2[3] >= 0 and np.isclose(np.linalg.norm(q2), 1.0)
    assert np.allclose(q2, qn, atol=1e-9) or np.allclose(q2, -qn, atol=1e-9)
    assert np.allclose(F.quat_to_matrix(q2), R, atol=1e-12)


def test_quaternion_batch_and_near_180_degree_rotations():
    rng = np.random.default_rng(1)
    Rs = np.stack([F.rot_x(np.pi), F.rot_y(np.pi - 1e-9), F.rot_z(-np.pi), random_rotation(rng)])
    qs = F.matrix_to_quat(Rs)
    assert qs.shape == (4, 4)
    assert np.allclose(F.quat_to_matrix(qs), Rs, atol=1e-12)
    # hand case: 90 deg about z is (0, 0, sin 45, cos 45) in TUM order
    assert np.allclose(F.matrix_to_quat(F.rot_z(np.pi / 2)), [0, 0, np.sqrt(0.5), np.sqrt(0.5)])


@SETTINGS
@given(v=vec3, o_la=angle)
def test_ned_enu_l_round_trips(v, o_la):
    assert np.allclose(F.l_to_ned(F.ned_to_l(v, o_la), o_la), v, atol=1e-9)
    assert np.allclose(F.l_to_enu(F.enu_to_l(v, o_la), o_la), v, atol=1e-9)
    assert np.isclose(np.linalg.norm(F.ned_to_l(v, o_la)), np.linalg.norm(v))
    # NED -> ENU -> L equals NED -> L directly
    assert np.allclose(F.enu_to_l(F.R_ENU_NED @ v, o_la), F.ned_to_l(v, o_la), atol=1e-9)
    assert_rotation(F.R_L_NED(o_la))
    assert_rotation(F.R_L_ENU(o_la))


@SETTINGS
@given(v=vec3)
def test_frd_flu_is_an_involution(v):
    assert np.array_equal(F.flu_to_frd(F.frd_to_flu(v)), v)
    assert np.array_equal(F.frd_to_flu(v), [v[0], -v[1], -v[2]])


@SETTINGS
@given(v=vec3, t=vec3, seed=st.integers(0, 2**32 - 1))
def test_camera_body_round_trip(v, t, seed):
    R = random_rotation(np.random.default_rng(seed))
    v_B = F.camera_to_body(v, R, t)
    assert np.allclose(v_B, R @ v + t, atol=1e-9)
    assert np.allclose(F.body_to_camera(v_B, R, t), v, atol=1e-8)


@SETTINGS
@given(r=st.floats(-3, 3), p=st.floats(-1.5, 1.5), y=angle, o_la=angle)
def test_autopilot_R_L_B_round_trip(r, p, y, o_la):
    R = F.R_L_B_from_autopilot(r, p, y, o_la)
    assert_rotation(R)
    r2, p2, y2 = F.autopilot_from_R_L_B(R, o_la)
    assert np.allclose(F.wrap_angle(np.array([r2 - r, p2 - p, y2 - y])), 0.0, atol=1e-8)


@SETTINGS
@given(a=hnp.arrays(float, 5, elements=st.floats(-1e3, 1e3)))
def test_wrap_angle_range_and_equivalence(a):
    w = F.wrap_angle(a)
    assert np.all((w >= -np.pi) & (w < np.pi))
    assert np.allclose(np.cos(w), np.cos(a), atol=1e-9) and np.allclose(np.sin(w), np.sin(a), atol=1e-9)


# --------------------------------------------------------------------------- hand cases
def test_o_la_90_deg_north_velocity_is_plus_x_l():
    # Y_L is north rotated 90 deg counter-clockwise (west), so X_L is north.
    assert np.allclose(F.ned_to_l([1.0, 0.0, 0.0], np.pi / 2), [1.0, 0.0, 0.0], atol=1e-15)
    assert np.allclose(F.ned_to_l([0.0, 1.0, 0.0], np.pi / 2), [0.0, -1.0, 0.0], atol=1e-15)   # east = -Y_L
    assert np.allclose(F.ned_to_l([0.0, 0.0, 1.0], np.pi / 2), [0.0, 0.0, -1.0])               # down = -Z_L


def test_o_la_0_is_enu_and_l_to_enu_is_rz():
    assert np.allclose(F.ned_to_l([1.0, 2.0, 3.0], 0.0), [2.0, 1.0, -3.0])
    a = 0.3
    assert np.allclose(F.l_to_enu([1.0, 0.0, 0.0], a), [np.cos(a), np.sin(a), 0.0])   # v_ENU = Rz(o_la) v_L
    assert np.allclose(F.rot_z(np.pi / 2) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])          # counter-clockwise


def test_ned_yaw_0_with_o_la_0_points_body_x_north():
    R = F.R_L_B_from_autopilot(0.0, 0.0, 0.0, 0.0)
    assert np.allclose(R[:, 0], [0.0, 1.0, 0.0])     # body x (forward) along +Y_L (north)
    assert np.allclose(R[:, 1], [-1.0, 0.0, 0.0])    # body y (left) along -X_L (west)
    assert np.allclose(R[:, 2], [0.0, 0.0, 1.0])     # body z up


def test_autopilot_roll_pitch_yaw_signs():
    # NED yaw +90 deg (east) with o_la = 0: body x along +X_L
    assert np.allclose(F.R_L_B_from_autopilot(0.0, 0.0, np.pi / 2, 0.0)[:, 0], [1.0, 0.0, 0.0], atol=1e-15)
    # positive FRD roll lowers the right side: the FLU left axis rises
    assert np.isclose(F.R_L_B_from_autopilot(0.1, 0.0, 0.0, 0.0)[2, 1], np.sin(0.1))
    # positive pitch raises the nose
    assert np.isclose(F.R_L_B_from_autopilot(0.0, 0.1, 0.0, 0.0)[2, 0], np.sin(0.1))
    # level flight: Euler yaw of R_L_B = pi/2 - (compass yaw) - o_la (spec's counter-clockwise o_la)
    for y, o in [(0.4, 0.0), (0.4, 0.3), (-2.0, 1.0)]:
        _, _, yaw_L = F.matrix_to_euler_zyx(F.R_L_B_from_autopilot(0.0, 0.0, y, o))
        assert np.isclose(F.wrap_angle(yaw_L - (np.pi / 2 - y - o)), 0.0, atol=1e-12)


def test_thesis_camera_mounting():
    R = F.R_BODY_CAMERA_THESIS
    assert_rotation(R)
    assert np.allclose(F.camera_to_body([0.0, 0.0, 1.0], R), [0.0, 0.0, -1.0])   # optical axis down
    assert np.allclose(F.camera_to_body([0.0, 1.0, 0.0], R), [1.0, 0.0, 0.0])    # image-down forward
    assert np.allclose(F.camera_to_body([1.0, 0.0, 0.0], R), [0.0, 1.0, 0.0])    # image-right left
    assert np.allclose(F.camera_to_body([0.0, 0.0, 1.0], R, [0.1, 0.0, 0.0]), [0.1, 0.0, -1.0])


def test_slerp_endpoints_midpoint_and_shortest_path():
    q0 = F.matrix_to_quat(F.rot_z(0.2))
    q1 = F.matrix_to_quat(F.rot_z(1.0))
    assert np.allclose(F.slerp(q0, q1, 0.0), q0) and np.allclose(F.slerp(q0, q1, 1.0), q1)
    assert np.allclose(F.quat_to_matrix(F.slerp(q0, q1, 0.5)), F.rot_z(0.6), atol=1e-12)
    assert np.allclose(F.quat_to_matrix(F.slerp(q0, q1, 0.25)), F.rot_z(0.4), atol=1e-12)
    # -q1 is the same rotation: slerp takes the short way, not through 2 pi - 0.8
    assert np.allclose(F.quat_to_matrix(F.slerp(q0, -q1, 0.5)), F.rot_z(0.6), atol=1e-12)
    # identical quaternions (the sin(theta) -> 0 branch)
    assert np.allclose(F.slerp(q0, q0, 0.3), q0)
    # batched
    s = np.array([0.0, 0.5, 1.0])
    out = F.slerp(np.tile(q0, (3, 1)), np.tile(q1, (3, 1)), s)
    assert out.shape == (3, 4) and np.allclose(F.quat_to_matrix(out[1]), F.rot_z(0.6))


@pytest.mark.parametrize("fn", [F.rot_x, F.rot_y, F.rot_z])
def test_elementary_rotations_broadcast(fn):
    a = np.linspace(-3, 3, 6).reshape(2, 3)
    R = fn(a)
    assert R.shape == (2, 3, 3, 3)
    assert_rotation(R)
    assert np.allclose(R[1, 2], fn(a[1, 2]))
