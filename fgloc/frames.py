"""Frames and rotations (flight-format spec, section 1).

Naming: ``R_A_B`` maps a vector in frame B into frame A (``v_A = R_A_B @ v_B``).

Frames: L (landmark frame, Z up), ENU, NED, B (body, FLU), FRD (autopilot body), C (OpenCV
camera).  The landmark alignment angle ``o_la`` rotates the landmark Y axis counter-clockwise
(about Up) from true north: ``v_ENU = Rz(o_la) @ v_L``.

Thesis note: the thesis builds the NED -> L map from its DCM with phi = 180 deg, theta = 0,
psi = O_LA (eq. 4.9-4.10) and says north aligns with Y_L and east with X_L; rolling by 180 deg
about north maps east to -X, contradicting its own text.  The spec's
``R_L_NED = Rz(o_la)^T R_ENU_NED`` (east -> +X_L, north -> +Y_L at o_la = 0) is used.

All functions broadcast over leading axes: angles of shape (...,) give matrices (..., 3, 3).
Only numpy is imported here.
"""
from __future__ import annotations

import numpy as np

#: NED -> ENU (swap north/east, flip down), spec section 1.
R_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: FLU -> FRD (and its own inverse), spec section 1.
R_FRD_FLU = np.diag([1.0, -1.0, -1.0])
#: The thesis camera mounting: downward camera, image-down pointing forward.
R_BODY_CAMERA_THESIS = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def wrap_angle(angle):
    """Wrap angles (radians) into [-pi, pi)."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def rot_x(angle):
    """Rotation by ``angle`` (radians, counter-clockwise) about x; shape (..., 3, 3). Eq. 4.3."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(angle):
    """Rotation about y; shape (..., 3, 3). Eq. 4.4."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(angle):
    """Rotation about z (counter-clockwise seen from +z); shape (..., 3, 3). Eq. 4.5."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def euler_zyx_to_matrix(roll, pitch, yaw):
    """Z-Y-X Euler angles -> rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` (eq. 4.7), (..., 3, 3)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def matrix_to_euler_zyx(R):
    """Rotation matrix (..., 3, 3) -> (roll, pitch, yaw), each (...,), the inverse of
    :func:`euler_zyx_to_matrix` with pitch in [-pi/2, pi/2] and roll, yaw in (-pi, pi]."""
    R = np.asarray(R, dtype=float)
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return roll, pitch, yaw


def R_L_ENU(o_la):
    """ENU -> L for the landmark alignment angle ``o_la``: ``Rz(o_la)^T``."""
    return np.swapaxes(rot_z(o_la), -1, -2)


def R_L_NED(o_la):
    """NED -> L: ``Rz(o_la)^T R_ENU_NED`` (spec section 1; replaces eq. 4.9-4.10)."""
    return R_L_ENU(o_la) @ R_ENU_NED


def dR_L_NED_do_la(o_la):
    """d R_L_NED / d o_la (..., 3, 3)."""
    c, s = np.cos(o_la), np.sin(o_la)
    z = np.zeros_like(c)
    return np.stack([np.stack([c, -s, z], -1), np.stack([-s, -c, z], -1), np.stack([z, z, z], -1)], -2)


def ned_to_l(v_ned, o_la):
    """Vectors (..., 3) in NED -> L."""
    return np.einsum("...ij,...j->...i", R_L_NED(o_la), np.asarray(v_ned, dtype=float))


def l_to_ned(v_l, o_la):
    """Vectors (..., 3) in L -> NED."""
    return np.einsum("...ji,...j->...i", R_L_NED(o_la), np.asarray(v_l, dtype=float))


def enu_to_l(v_enu, o_la):
    """Vectors (..., 3) in ENU -> L."""
    return np.einsum("...ij,...j->...i", R_L_ENU(o_la), np.asarray(v_enu, dtype=float))


def l_to_enu(v_l, o_la):
    """Vectors (..., 3) in L -> ENU."""
    return np.einsum("...ij,...j->...i", rot_z(o_la), np.asarray(v_l, dtype=float))


def frd_to_flu(v_frd):
    """Body vectors (..., 3) FRD -> FLU (R_FLU_FRD = R_FRD_FLU, its own inverse)."""
    return np.asarray(v_frd, dtype=float) @ R_FRD_FLU.T


flu_to_frd = frd_to_flu


def R_L_B_from_autopilot(roll, pitch, yaw, o_la):
    """Body (FLU) orientation in L from the autopilot's FRD-in-NED Euler angles (radians).

    ``R_L_B = Rz(o_la)^T R_ENU_NED R_NED_FRD(roll, pitch, yaw) R_FRD_FLU`` (spec section 1).
    Thesis note: eq. 4.14 ``psi = u_psi - O_LA`` (yaw measured from Y_L) holds only for a
    clockwise O_LA and level flight; with the spec's counter-clockwise O_LA the level-flight
    Euler yaw of R_L_B is ``pi/2 - u_psi - O_LA``, and roll/pitch couple through the full
    rotation, which is what this function computes.  Shape (..., 3, 3).
    """
    return R_L_NED(o_la) @ euler_zyx_to_matrix(roll, pitch, yaw) @ R_FRD_FLU


def autopilot_from_R_L_B(R_L_B, o_la):
    """Inverse of :func:`R_L_B_from_autopilot`: the FRD-in-NED (roll, pitch, yaw)."""
    R_NED_FRD = np.swapaxes(R_L_NED(o_la), -1, -2) @ np.asarray(R_L_B, dtype=float) @ R_FRD_FLU
    return matrix_to_euler_zyx(R_NED_FRD)


def camera_to_body(v_c, R_body_camera, t_body_camera=(0.0, 0.0, 0.0)):
    """Points (..., 3) in the camera frame C -> body frame B: ``R_body_camera v_C + t``."""
    return np.asarray(v_c, dtype=float) @ np.asarray(R_body_camera, float).T + np.asarray(t_body_camera, float)


def body_to_camera(v_b, R_body_camera, t_body_camera=(0.0, 0.0, 0.0)):
    """Points (..., 3) in the body frame B -> camera frame C."""
    return (np.asarray(v_b, dtype=float) - np.asarray(t_body_camera, float)) @ np.asarray(R_body_camera, float)


def matrix_to_quat(R):
    """Rotation (..., 3, 3) -> unit quaternion (..., 4) in TUM order (qx, qy, qz, qw), qw >= 0.

    Shepperd's method, vectorised: for each matrix the largest of (w, x, y, z) is computed from
    the diagonal and the others from the off-diagonal sums/differences, which is stable for
    every rotation.
    """
    R = np.asarray(R, dtype=float)
    m = R.reshape(-1, 3, 3)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    # 4 * (w^2, x^2, y^2, z^2), pick the largest per matrix
    d = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    big = np.argmax(d, axis=1)
    s = 2.0 * np.sqrt(np.clip(d[np.arange(len(m)), big], 1e-300, None))     # 4 * largest component
    zy, xz, yx = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    xy, xz_p, yz = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
    cand = np.stack([
        np.stack([zy / s, xz / s, yx / s, 0.25 * s], -1),           # w largest
        np.stack([0.25 * s, xy / s, xz_p / s, zy / s], -1),         # x largest
        np.stack([xy / s, 0.25 * s, yz / s, xz / s], -1),           # y largest
        np.stack([xz_p / s, yz / s, 0.25 * s, yx / s], -1),         # z largest
    ], 1)
    q = cand[np.arange(len(m)), big]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1.0
    return q.reshape(R.shape[:-2] + (4,))


def quat_to_matrix(q):
    """Quaternion (..., 4) in TUM order (qx, qy, qz, qw), normalised here -> rotation (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def slerp(q0, q1, s):
    """Spherical interpolation between unit quaternions (..., 4) (TUM order) at fraction s."""
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    s = np.asarray(s, float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_t = np.sin(theta)
    small = sin_t < 1e-9
    w0 = np.where(small, 1.0 - s, np.sin((1.0 - s) * theta) / np.where(small, 1.0, sin_t))
    w1 = np.where(small, s, np.sin(s * theta) / np.where(small, 1.0, sin_t))
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


# --------------------------------------------------------------------------- SO(3) exp / log
def skew(v):
    """Cross-product matrices ``[v]x`` (..., 3, 3) of vectors (..., 3): ``[v]x u = v x u``."""
    v = np.asarray(v, float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def so3_exp(w):
    """Rotation matrices (..., 3, 3) ``Exp(w)`` of rotation vectors (..., 3) (Rodrigues)."""
    w = np.asarray(w, float)
    th2 = np.sum(w * w, axis=-1)[..., None, None]
    th = np.sqrt(th2)
    small = th2 < 1e-12
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(th) / np.where(small, 1.0, th))
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(th)) / np.where(small, 1.0, th2))
    W = skew(w)
    return np.eye(3) + a * W + b * (W @ W)


def so3_log(R):
    """Rotation vectors (..., 3) ``Log(R)`` of rotations (..., 3, 3), angles in [0, pi].

    Near pi the axis comes from the symmetric part (the antisymmetric one vanishes there)."""
    R = np.asarray(R, float)
    tr = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    c = np.clip(0.5 * (tr - 1.0), -1.0, 1.0)
    th = np.arccos(c)
    v = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = np.sin(th)
    small = th < 1e-6
    scale = np.where(small, 1.0 + th * th / 6.0, th / np.where(small, 1.0, s))
    w = v * scale[..., None]
    near_pi = th > np.pi - 1e-3
    if np.any(near_pi):
        Rp = R[near_pi]
        B = 0.5 * (Rp + np.swapaxes(Rp, -1, -2)) - c[near_pi][:, None, None] * np.eye(3)
        col = np.argmax(np.stack([B[:, 0, 0], B[:, 1, 1], B[:, 2, 2]], -1), axis=-1)
        axis = B[np.arange(len(Rp)), :, col]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        sign = np.where(np.sum(axis * v[near_pi], -1) < 0, -1.0, 1.0)
        w[near_pi] = axis * (sign * th[near_pi])[:, None]
    return w


def so3_right_jacobian_inv(w):
    """``Jr^-1(w)`` (..., 3, 3): ``Log(Exp(w) Exp(d)) = w + Jr^-1(w) d`` to first order."""
    w = np.asarray(w, float)
    th2 = np.sum(w * w, axis=-1)[..., None, None]
    th = np.sqrt(th2)
    small = th2 < 1e-10
    safe = np.where(small, 1.0, th)
    c = np.where(small, 1.0 / 12.0 + th2 / 720.0,
                 1.0 / np.where(small, 1.0, th2) - (1.0 + np.cos(th)) / (2.0 * safe * np.sin(safe)))
    W = skew(w)
    return np.eye(3) + 0.5 * W + c * (W @ W)


def so3_right_jacobian(w):
    """``Jr(w)`` (..., 3, 3): ``Exp(w + d) = Exp(w) Exp(Jr(w) d)`` to first order."""
    w = np.asarray(w, float)
    th2 = np.sum(w * w, axis=-1)[..., None, None]
    th = np.sqrt(th2)
    small = th2 < 1e-10
    safe = np.where(small, 1.0, th)
    a = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(safe)) / np.where(small, 1.0, th2))
    b = np.where(small, 1.0 / 6.0 - th2 / 120.0, (safe - np.sin(safe)) / (np.where(small, 1.0, th2) * safe))
    W = skew(w)
    return np.eye(3) - a * W + b * (W @ W)


def autopilot_A(att_ned):
    """``A = R_ENU_NED R_NED_FRD R_FRD_FLU`` (..., 3, 3) of the autopilot attitude, so that its
    R_L_B is ``Rz(o_la)^T A`` (spec section 1).  ``att_ned``: (roll, pitch, yaw) (..., 3) or
    the matrices R_NED_FRD (..., 3, 3)."""
    att = np.asarray(att_ned, dtype=float)
    if att.shape[-2:] != (3, 3):
        att = euler_zyx_to_matrix(att[..., 0], att[..., 1], att[..., 2])
    return R_ENU_NED @ att @ R_FRD_FLU
