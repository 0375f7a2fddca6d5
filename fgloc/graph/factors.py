"""The smoother's factors: residuals as pure numpy functions over many factors at once, and
``gtsam.CustomFactor`` factories around them.

Each residual function (``*_error``) takes arrays of m factors and returns the unwhitened
residuals and their Jacobians, so the same code serves one factor (a ``CustomFactor`` that
evaluates itself from whatever ``gtsam.Values`` it is handed) and all factors of a graph at
once (:mod:`fgloc.graph.evaluator`, which the batch optimiser uses).  Poses are ``wTb``: R_L_B
and p_L of the FLU body in L, perturbed on the right (``R Exp(w)``, ``p + R dp``), tangent
order [rotation, translation] as in GTSAM.

- attitude prior (eq. 4.14 replaced by the spec's R_L_B), optionally shifted in time;
- velocity-between (eq. 4.13 with eq. 4.9-4.10 replaced by the spec's R_L_NED), optionally
  shifted in time;
- landmark factors, RAE (eq. 4.22-4.27 through ``fgloc.models``) or the 12 corner pixels,
  with the calibration of a real flight: the camera misalignment ``M`` (spec section 5,
  ``R_body_camera_effective = R_body_camera M``), the landmark as a variable, and the
  rolling shutter — each point at the pose of its image row's time ``t + tau``,
  ``tau = readout_time * row / height`` (spec section 1), the pose moved over tau with the
  velocity of the neighbouring frames' poses and the body rate:
  ``p(tau) = p_k + tau (p_b - p_a) / (t_b - t_a)``, ``R(tau) = R_k Exp(tau omega_B)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import gtsam
import numpy as np

from fgloc import camera as camera_model
from fgloc.camera import INTRINSICS
from fgloc.frames import (R_FRD_FLU, R_L_NED, autopilot_A, dR_L_NED_do_la, skew, so3_exp, so3_log,
                          so3_right_jacobian, so3_right_jacobian_inv)
from fgloc.models import cartesian_to_rae, rae_jacobian, rae_residual

_EZ = np.array([0.0, 0.0, 1.0])
_R_FLU_FRD = R_FRD_FLU.T


def Rz_T(o_la: float) -> np.ndarray:
    """``Rz(o_la)^T`` (3, 3): ENU -> L."""
    c, s = math.cos(o_la), math.sin(o_la)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def autopilot_R_L_B(att_ned, o_la) -> np.ndarray:
    """R_L_B (..., 3, 3) measured by the autopilot (spec section 1)."""
    return Rz_T(o_la) @ autopilot_A(att_ned)


def frd_to_flu_rate(omega_frd) -> np.ndarray:
    """Body rates FRD -> FLU (..., 3)."""
    return np.asarray(omega_frd, float) @ _R_FLU_FRD.T


# --------------------------------------------------------------------------- attitude
def attitude_error(R_L_B, o_la: float, A, omega_B=None):
    """Attitude prior residuals ``Log(M^T R_L_B)`` (m, 3), body tangent, rad, with
    ``M = Rz(o_la)^T A`` the autopilot's R_L_B (eq. 4.14 with the spec's R_L_B).

    R_L_B (m, 3, 3) pose rotations; A (m, 3, 3) :func:`autopilot_A` at the frames; omega_B
    (m, 3) FLU body rate of the autopilot attitude when the frame time is a variable.
    Returns ``(e, H_pose (m, 3, 6), H_ola (m, 3, 1), H_shift (m, 3, 1) or None)``:
    ``de/dw = Jr^-1(e)``; ``M(o + d) = M Exp(-d A^T e_z)`` gives ``de/do = Jr^-1(e) R^T e_z``;
    a time shift d gives ``M(t + d) = M Exp(omega_B d)``, ``de/dd = -Jr^-1(e) R_e^T omega_B``.
    """
    R = np.asarray(R_L_B, float)
    M = Rz_T(o_la) @ np.asarray(A, float)
    R_e = np.swapaxes(M, -1, -2) @ R
    e = so3_log(R_e)
    Jinv = so3_right_jacobian_inv(e)
    H_pose = np.concatenate([Jinv, np.zeros_like(Jinv)], axis=-1)
    H_ola = Jinv @ R[..., 2, :, None]                                 # Jr^-1 R^T e_z
    H_shift = None
    if omega_B is not None:
        H_shift = -(Jinv @ np.einsum("mji,mj->mi", R_e, np.asarray(omega_B, float))[..., None])
    return e, H_pose, H_ola, H_shift


def attitude_prior_error(R_L_B, o_la, rpy_ned, omega_B=None, A=None):
    """:func:`attitude_error` of one factor: ``(e (3,), H_pose (3, 6), H_ola (3, 1), H_shift)``;
    ``rpy_ned`` (roll, pitch, yaw) or R_NED_FRD."""
    A = autopilot_A(rpy_ned) if A is None else np.asarray(A, float)
    w = None if omega_B is None else np.asarray(omega_B, float)[None]
    e, Hp, Ho, Ht = attitude_error(np.asarray(R_L_B, float)[None], float(o_la), A[None], w)
    return e[0], Hp[0], Ho[0], None if Ht is None else Ht[0]


# --------------------------------------------------------------------------- velocity
def velocity_error(p_a, R_a, p_b, R_b, o_la: float, delta_ned, rate_ned=None):
    """Velocity-between residuals ``(p_b - p_a) - R_L_NED(o_la) delta_ned`` (m, 3), metres.

    ``delta_ned`` (m, 3) is the integral of the telemetry NED velocity over each frame
    interval (eq. 4.13 for irregular spacing); ``rate_ned`` (m, 3) its derivative by a shift of
    the interval, ``v(b) - v(a)``, when the shift is a variable.  Returns ``(e, H_a (m, 3, 6),
    H_b (m, 3, 6), H_ola (m, 3, 1), H_shift (m, 3, 1) or None)``.
    """
    Rln = R_L_NED(o_la)
    d = np.asarray(delta_ned, float)
    e = np.asarray(p_b, float) - np.asarray(p_a, float) - d @ Rln.T     # eq. 4.13 (spec R_L_NED)
    m = len(e)
    H_a = np.concatenate([np.zeros((m, 3, 3)), -np.asarray(R_a, float)], axis=-1)
    H_b = np.concatenate([np.zeros((m, 3, 3)), np.asarray(R_b, float)], axis=-1)
    H_ola = -(d @ dR_L_NED_do_la(o_la).T)[..., None]
    H_shift = None if rate_ned is None else -(np.asarray(rate_ned, float) @ Rln.T)[..., None]
    return e, H_a, H_b, H_ola, H_shift


def velocity_between_error(p_prev_L, R_prev, p_cur_L, R_cur, o_la, delta_ned, rate_ned=None):
    """:func:`velocity_error` of one factor: ``(e (3,), H_prev, H_cur, H_ola, H_shift)``."""
    rate = None if rate_ned is None else np.asarray(rate_ned, float)[None]
    e, Ha, Hb, Ho, Ht = velocity_error(np.asarray(p_prev_L, float)[None], np.asarray(R_prev, float)[None],
                                       np.asarray(p_cur_L, float)[None], np.asarray(R_cur, float)[None],
                                       float(o_la), np.asarray(delta_ned, float)[None], rate)
    return e[0], Ha[0], Hb[0], Ho[0], None if Ht is None else Ht[0]


# --------------------------------------------------------------------------- landmarks
@dataclass(frozen=True)
class LandmarkJacobians:
    """Jacobians of m landmark factors' residuals (m, d) w.r.t. each of their variables:
    pose k, neighbour poses a and b (the rolling shutter's velocity; zero without it), the
    misalignment (3), the landmark's corner 0 (3), its yaw about Z_L (1: the points' offsets
    from corner 0 turn with it), the readout time (1) and, for corners
    through the plumb_bob lens, its :data:`INTRINSICS` (8)."""

    pose: np.ndarray
    pose_a: np.ndarray
    pose_b: np.ndarray
    misalignment: np.ndarray
    landmark: np.ndarray
    readout: np.ndarray
    landmark_yaw: np.ndarray | None = None
    intrinsics: np.ndarray | None = None


def shutter_weights(h_a, h_b, tau):
    """Weights (c_a, c_b) (m, c) and their tau-derivatives of the motion over a row's delay:
    ``x(tau) - x_k = c_a (x_a - x_k) + c_b (x_b - x_k)`` for the neighbour frames at -h_a and
    +h_b seconds (m,; 0: that neighbour is absent), tau (m, c) s.  Both present: the quadratic
    through the three (Lagrange); one: the straight line to it; none: no motion."""
    ha = np.asarray(h_a, float)[:, None]
    hb = np.asarray(h_b, float)[:, None]
    both = (ha > 0) & (hb > 0)
    only_b = (ha <= 0) & (hb > 0)
    only_a = (ha > 0) & (hb <= 0)
    H = np.where(both, ha + hb, 1.0)
    sa, sb = np.where(ha > 0, ha, 1.0), np.where(hb > 0, hb, 1.0)
    c_a = np.where(both, tau * (tau - hb) / (sa * H), np.where(only_a, -tau / sa, 0.0))
    c_b = np.where(both, tau * (tau + ha) / (sb * H), np.where(only_b, tau / sb, 0.0))
    d_a = np.where(both, (2 * tau - hb) / (sa * H), np.where(only_a, -1.0 / sa, 0.0)) * np.ones_like(tau)
    d_b = np.where(both, (2 * tau + ha) / (sb * H), np.where(only_b, 1.0 / sb, 0.0)) * np.ones_like(tau)
    return c_a, c_b, d_a, d_b


def landmark_error(kind: str, R_k, p_k, p_a, R_a, p_b, R_b, h_ab, row_fraction, readout: float, omega_B,
                   p_landmark_L, offsets_L, M, R_bc, t_bc, z, camera=None, jacobians: bool = True,
                   lens_jacobian: bool = False, slots=None):
    """Residuals (m, d) of m landmark factors and their Jacobians (see module doc).

    kind : ``"rae"`` (d = 3: the RAE of corner 0, eq. 4.22-4.27, angles wrapped) or
        ``"corners"`` (d = 2c: the c corner pixels).
    R_k (m, 3, 3), p_k (m, 3) : pose of the detection's frame; p_a, R_a, p_b, R_b : the
        neighbour frames' poses, ``h_ab`` (m, 2) seconds before and after it (0: absent).  The
        pose at a row's delay tau follows the quadratic through the three poses
        (:func:`shutter_weights`): ``p(tau) = p_k + c_a (p_a - p_k) + c_b (p_b - p_k)`` and
        ``R(tau) = R_k Exp(c_a Log(R_k^T R_a) + c_b Log(R_k^T R_b))``, or, with ``omega_B``
        (m, 3) the telemetry's FLU body rate, ``R(tau) = R_k Exp(tau omega_B)``.
    row_fraction (m, c) : image row / height of each point; ``readout`` s.  p_landmark_L
        (m, 3) corner 0; offsets_L (m, c, 3) each point's offset from corner 0 in L (RAE:
        zeros, c = 1).  M (3, 3) misalignment; R_bc (3, 3), t_bc (3,) the nominal mounting.
        z : RAE (m, 3) or pixels (m, c, 2).
    camera : for corners, the lens (anything with ``K``, ``dist``, ``distortion_model``,
        projected by :func:`fgloc.camera.project_with_jacobians`); ``lens_jacobian``: also
        the Jacobian with respect to its :data:`~fgloc.camera.INTRINSICS` (plumb_bob).
    slots : the :class:`LandmarkJacobians` wanted besides ``pose`` (default all); the others
        are None.
    """
    R_k = np.asarray(R_k, float)
    m = len(R_k)
    rho = np.asarray(row_fraction, float).reshape(m, -1)
    c = rho.shape[1]
    h = np.asarray(h_ab, float).reshape(m, 2)
    tau = readout * rho                                                # (m, c) s after the stamp
    c_a, c_b, d_a, d_b = shutter_weights(h[:, 0], h[:, 1], tau)
    p_k = np.asarray(p_k, float)
    R_a, R_b = np.asarray(R_a, float), np.asarray(R_b, float)
    dpa, dpb = np.asarray(p_a, float) - p_k, np.asarray(p_b, float) - p_k
    shift = c_a[..., None] * dpa[:, None] + c_b[..., None] * dpb[:, None]         # p(tau) - p_k
    if omega_B is None:                                                # the neighbour poses' rotation
        phi_a = so3_log(np.swapaxes(R_k, -1, -2) @ R_a)
        phi_b = so3_log(np.swapaxes(R_k, -1, -2) @ R_b)
        phi = c_a[..., None] * phi_a[:, None] + c_b[..., None] * phi_b[:, None]
    else:
        w = np.asarray(omega_B, float)
        phi = tau[..., None] * w[:, None, :]
    E = so3_exp(phi)                                                   # (m, c, 3, 3) R(tau) = R_k E
    offs = np.asarray(offsets_L, float).reshape(m, c, 3)
    P = np.asarray(p_landmark_L, float)[:, None, :] + offs
    y = P - p_k[:, None, :] - shift
    q = np.einsum("mji,mcj->mci", R_k, y)                              # R_k^T y
    u = np.einsum("mcji,mcj->mci", E, q)                               # body vector at the row's time
    Rm = np.asarray(R_bc, float) @ np.asarray(M, float)
    X_C = (u - t_bc) @ Rm                                              # Rm^T (u - t_bc)
    if kind == "rae":
        w_N = X_C[:, 0] @ np.asarray(R_bc, float).T + t_bc             # in the nominal body frame
        e = rae_residual(cartesian_to_rae(w_N), z)                     # eq. 4.25-4.27, angles wrapped
        if not jacobians:
            return e, None
        G = (rae_jacobian(w_N) @ R_bc)[:, None]                        # (m, 1, 3, 3) de / dX_C
        Hk = None
    else:
        uv, G, Hk = camera_model.project_with_jacobians(X_C.reshape(-1, 3), camera,
                                                         intrinsics=jacobians and lens_jacobian)
        e = (uv.reshape(m, c, 2) - np.asarray(z, float).reshape(m, c, 2)).reshape(m, 2 * c)
        if not jacobians:
            return e, None
        G = G.reshape(m, c, 2, 3)
    d = e.shape[1]
    Gu = G @ Rm.T                                                      # de / du
    Et = np.swapaxes(E, -1, -2)
    GuEt = Gu @ Et                                                     # de / dq
    GuEtRt = GuEt @ np.swapaxes(R_k, -1, -2)[:, None]                  # de / dy (L)
    # translation: y = P - p_k - c_a (p_a - p_k) - c_b (p_b - p_k); dp = R dp_local
    H_pos = -GuEt * (1.0 - c_a - c_b)[..., None, None]
    Ha_pos = -(GuEtRt @ R_a[:, None]) * c_a[..., None, None]
    Hb_pos = -(GuEtRt @ R_b[:, None]) * c_b[..., None, None]
    # rotation: u = Exp(phi)^T R_k^T y, du/dphi = E^T [q]x Jr(-phi)
    H_rot = GuEt @ skew(q)
    Hphi = GuEt @ skew(q) @ so3_right_jacobian(-phi)                   # de / dphi
    if slots is None or "readout" in slots:
        dydtau = -(d_a[..., None] * dpa[:, None] + d_b[..., None] * dpb[:, None])
        du_dtau = np.einsum("mcij,mcj->mci", Et, np.einsum("mji,mcj->mci", R_k, dydtau))
    zeros3 = np.zeros_like(H_rot)
    Ha_rot = Hb_rot = zeros3
    if omega_B is None:
        # phi_x = Log(R_k^T R_x): d/dtheta_x = Jr^-1(phi_x), d/dtheta_k = -Jr^-1(phi_x) (R_k^T R_x)^T
        Ja, Jb = so3_right_jacobian_inv(phi_a), so3_right_jacobian_inv(phi_b)
        Da, Db = np.swapaxes(R_k, -1, -2) @ R_a, np.swapaxes(R_k, -1, -2) @ R_b
        Ha_rot = (Hphi @ Ja[:, None]) * c_a[..., None, None]
        Hb_rot = (Hphi @ Jb[:, None]) * c_b[..., None, None]
        H_rot = H_rot - (Hphi @ (Ja @ np.swapaxes(Da, -1, -2))[:, None]) * c_a[..., None, None] \
            - (Hphi @ (Jb @ np.swapaxes(Db, -1, -2))[:, None]) * c_b[..., None, None]
        dphi = d_a[..., None] * phi_a[:, None] + d_b[..., None] * phi_b[:, None]
    else:
        dphi = np.broadcast_to(w[:, None, :], phi.shape)
    want = (lambda name: True) if slots is None else (lambda name: name in slots)
    H_ro = None
    if want("readout"):
        H_ro = (np.einsum("mcij,mcj->mci", Gu, du_dtau) + np.einsum("mcij,mcj->mci", Hphi, dphi)) * rho[..., None]
    jac = LandmarkJacobians(
        pose=np.concatenate([H_rot, H_pos], -1).reshape(m, d, 6),
        pose_a=np.concatenate([Ha_rot, Ha_pos], -1).reshape(m, d, 6) if want("pose_a") else None,
        pose_b=np.concatenate([Hb_rot, Hb_pos], -1).reshape(m, d, 6) if want("pose_b") else None,
        misalignment=(G @ skew(X_C)).reshape(m, d, 3) if want("misalignment") else None,
        landmark_yaw=(np.einsum("mcij,mcj->mci", GuEtRt, np.cross(_EZ, offs)).reshape(m, d, 1)
                      if want("landmark_yaw") else None),
        landmark=GuEtRt.reshape(m, d, 3) if want("landmark") else None,
        readout=None if H_ro is None else H_ro.reshape(m, d, 1),
        intrinsics=None if Hk is None else Hk.reshape(m, d, len(INTRINSICS)))
    return e, jac


def rae_error(R_L_B, p_L, p_landmark_L, z_rae, jacobians: bool = True):
    """One RAE factor without calibration: ``(e (3,), H_pose (3, 6), H_landmark (3, 3))``."""
    one = np.zeros((1, 3))
    e, J = landmark_error("rae", np.asarray(R_L_B, float)[None], np.asarray(p_L, float)[None], one, np.eye(3)[None],
                          one, np.eye(3)[None], np.zeros((1, 2)), np.zeros((1, 1)), 0.0, one,
                          np.asarray(p_landmark_L, float)[None], np.zeros((1, 1, 3)), np.eye(3), np.eye(3),
                          np.zeros(3), np.asarray(z_rae, float)[None], jacobians=jacobians)
    if not jacobians:
        return e[0], None, None
    return e[0], J.pose[0], J.landmark[0]


def corner_error(wTb: gtsam.Pose3, bTc: gtsam.Pose3, calibration: gtsam.Cal3DS2, points_L, uv):
    """Reprojection residuals (2n,) of corners ``points_L`` (n, 3) against pixels ``uv`` (n, 2)
    through GTSAM's ``PinholeCameraCal3DS2`` (the reference the corner factors are tested
    against).  Returns ``(e, H_pose (2n, 6), H_points (n, 2, 3))``."""
    Hc = np.zeros((6, 6), order="F")
    wTc = wTb.compose(bTc, Hc, None)
    cam = gtsam.PinholeCameraCal3DS2(wTc, calibration)
    n = len(points_L)
    e = np.empty(2 * n)
    H_pose = np.empty((2 * n, 6))
    H_pts = np.empty((n, 2, 3))
    Dp = np.zeros((2, 6), order="F")
    Dx = np.zeros((2, 3), order="F")
    for i in range(n):
        e[2 * i:2 * i + 2] = cam.project(points_L[i], Dp, Dx, None) - uv[i]
        H_pose[2 * i:2 * i + 2] = Dp @ Hc
        H_pts[i] = Dx
    return e, H_pose, H_pts


def scalar_prior_factor(key: int, mean: float, sigma: float):
    """Prior on a 1-vector variable (O_LA, time offset, latency, readout)."""
    return gtsam.PriorFactorVector(key, np.array([mean], float), gtsam.noiseModel.Isotropic.Sigma(1, sigma))


def rae_factor(noise_model, pose_key: int, z_rae, p_landmark_L=None, landmark_key: int | None = None):
    """The plain RAE landmark factor (global shutter, nominal mounting) on ``X(k)`` [and
    ``L(j)`` when the landmark is a variable]: the factor the smoother's landmark factors
    reduce to without calibration, with a built-in twin (``BearingRangeFactor3D``)."""
    z = np.array(z_rae, float)
    if landmark_key is None:
        p_lm = np.array(p_landmark_L, float)

        def error_func(this, values, H):
            pose = values.atPose3(pose_key)
            e, Hp, _ = rae_error(pose.rotation().matrix(), pose.translation(), p_lm, z, H is not None)
            if H is not None:
                H[0] = Hp
            return e

        return gtsam.CustomFactor(noise_model, [pose_key], error_func)

    def error_func_lm(this, values, H):
        pose = values.atPose3(pose_key)
        e, Hp, Hl = rae_error(pose.rotation().matrix(), pose.translation(), values.atPoint3(landmark_key), z,
                              H is not None)
        if H is not None:
            H[0], H[1] = Hp, Hl
        return e

    return gtsam.CustomFactor(noise_model, [pose_key, landmark_key], error_func_lm)
