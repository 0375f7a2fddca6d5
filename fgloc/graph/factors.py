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
  ``tau = readout_time * row / height`` (spec section 1), the pose moved over tau along the
  polynomial through the neighbouring frames' poses (:func:`shutter_weights`), or turned
  with the telemetry's body rate ``R(tau) = R_k Exp(tau omega_B)``.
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
#: The Jacobian slots of the neighbour frames' poses, in the order of ``p_n``/``R_n``/``h``.
NEIGHBOUR_SLOTS = ("pose_a", "pose_b", "pose_c", "pose_d")


@dataclass(frozen=True)
class LandmarkJacobians:
    """Jacobians of m landmark factors' residuals (m, d) w.r.t. each of their variables:
    pose k, the neighbour poses a, b, c, d (the rolling shutter's motion; zero without it), the
    misalignment (3), the landmark's corner 0 (3), its yaw about Z_L (1: the points' offsets
    from corner 0 turn with it), the readout time (1) and, for corners through a plumb_bob
    lens, its :data:`~fgloc.camera.INTRINSICS` (8).  A slot not asked for is None."""

    pose: np.ndarray
    pose_a: np.ndarray | None = None
    pose_b: np.ndarray | None = None
    pose_c: np.ndarray | None = None
    pose_d: np.ndarray | None = None
    misalignment: np.ndarray | None = None
    landmark: np.ndarray | None = None
    readout: np.ndarray | None = None
    landmark_yaw: np.ndarray | None = None
    intrinsics: np.ndarray | None = None


def shutter_weights(h, tau):
    """Lagrange weights ``c`` (m, c, J) and their tau-derivatives of the motion over a row's
    delay: ``x(tau) - x_k = sum_j c_j (x_j - x_k)`` for the J neighbour frames at ``h`` (m, J)
    seconds from frame k (signed; 0: that neighbour is absent), tau (m, c) s.  The polynomial
    through frame k and the neighbours present: with four the quartic, with three the cubic,
    with two the quadratic, with one the straight line, with none no motion."""
    h = np.asarray(h, float)
    m, J = h.shape
    tau = np.asarray(tau, float)[..., None]                       # (m, c, 1)
    T = np.concatenate([np.zeros((m, 1)), h], axis=1)[:, None, :]  # (m, 1, J + 1): node 0 is frame k
    have = np.concatenate([np.ones((m, 1), bool), h != 0], axis=1)[:, None, :]
    c = np.zeros(tau.shape[:2] + (J,))
    d = np.zeros_like(c)
    for j in range(1, J + 1):
        # an absent neighbour j sits on frame k's node: its terms are computed, then masked
        Tj = np.where(have[..., j:j + 1], T[..., j:j + 1], np.inf)
        den = np.where(have & (np.arange(J + 1) != j), Tj - T, 1.0)
        f = np.where(have & (np.arange(J + 1) != j), (tau - T) / den, 1.0)        # (m, c, J + 1)
        on = have[..., j]
        c[..., j - 1] = np.where(on, np.prod(f, axis=-1), 0.0)
        dj = np.zeros(tau.shape[:2])
        for l in range(J + 1):                                       # product rule
            if l == j:
                continue
            rest = np.prod(np.where(np.arange(J + 1) == l, 1.0, f), axis=-1)
            dj = dj + np.where(have[..., l], rest / den[..., l], 0.0)
        d[..., j - 1] = np.where(on, dj, 0.0)
    return c, d


def landmark_error(kind: str, R_k, p_k, p_n, R_n, h, row_fraction, readout: float, omega_B,
                   p_landmark_L, offsets_L, M, R_bc, t_bc, z, camera=None, jacobians: bool = True,
                   lens_jacobian: bool = False, slots=None, weights=None):
    """Residuals (m, d) of m landmark factors and their Jacobians (see module doc).

    kind : ``"rae"`` (d = 3: the RAE of corner 0, eq. 4.22-4.27, angles wrapped) or
        ``"corners"`` (d = 2c: the c corner pixels).
    R_k (m, 3, 3), p_k (m, 3) : pose of the detection's frame; p_n (m, J, 3), R_n (m, J, 3, 3)
        : the neighbour frames' poses, ``h`` (m, J) seconds from frame k to each (signed; 0:
        absent).  The pose at a row's delay tau follows the polynomial through frame k and its
        neighbours (:func:`shutter_weights`): ``p(tau) = p_k + sum_j c_j (p_j - p_k)`` and
        ``R(tau) = R_k Exp(sum_j c_j Log(R_k^T R_j))``, or, with ``omega_B`` (m, 3) the
        telemetry's FLU body rate, ``R(tau) = R_k Exp(tau omega_B)``.
    row_fraction (m, c) : image row / height of each point; ``readout`` s.  p_landmark_L
        (m, 3) corner 0; offsets_L (m, c, 3) each point's offset from corner 0 in L (RAE:
        zeros, c = 1).  M (3, 3) misalignment; R_bc (3, 3), t_bc (3,) the nominal mounting.
        z : RAE (m, 3) or pixels (m, c, 2).
    camera : for corners, the lens (anything with ``K``, ``dist``, ``distortion_model``,
        projected by :func:`fgloc.camera.project_with_jacobians`); ``lens_jacobian``: also
        the Jacobian with respect to its :data:`~fgloc.camera.INTRINSICS` (plumb_bob).
    slots : the :class:`LandmarkJacobians` wanted besides ``pose`` (default all); the others
        are None.  weights : ``shutter_weights(h, readout * row_fraction)`` when the caller
        has them already.
    """
    R_k = np.asarray(R_k, float)
    m = len(R_k)
    rho = np.asarray(row_fraction, float).reshape(m, -1)
    c = rho.shape[1]
    h = np.asarray(h, float).reshape(m, -1)
    J = h.shape[1]
    tau = readout * rho                                                # (m, c) s after the stamp
    cw, dw = shutter_weights(h, tau) if weights is None else weights  # (m, c, J)
    p_k = np.asarray(p_k, float)
    R_n = np.asarray(R_n, float).reshape(m, J, 3, 3)
    dp = np.asarray(p_n, float).reshape(m, J, 3) - p_k[:, None]        # p_j - p_k
    shift = np.einsum("mcj,mji->mci", cw, dp)                          # p(tau) - p_k
    R_kT = np.swapaxes(R_k, -1, -2)
    if omega_B is None:                                                # the neighbour poses' rotation
        D = R_kT[:, None] @ R_n                                        # (m, J, 3, 3) R_k^T R_j
        phi_n = so3_log(D)                                             # (m, J, 3)
        phi = np.einsum("mcj,mji->mci", cw, phi_n)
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
    want = (lambda name: True) if slots is None else (lambda name: name in slots)
    Gu = G @ Rm.T                                                      # de / du
    Et = np.swapaxes(E, -1, -2)
    GuEt = Gu @ Et                                                     # de / dq
    GuEtRt = GuEt @ R_kT[:, None]                                      # de / dy (L)
    # translation: y = P - p_k - sum_j c_j (p_j - p_k); dp = R dp_local
    H_pos = -GuEt * (1.0 - cw.sum(-1))[..., None, None]
    # rotation: u = Exp(phi)^T R_k^T y, du/dphi = E^T [q]x Jr(-phi)
    H_rot = GuEt @ skew(q)
    Hphi = GuEt @ skew(q) @ so3_right_jacobian(-phi)                   # de / dphi
    neighbours = []
    if omega_B is None:
        # phi_j = Log(R_k^T R_j): d/dtheta_j = Jr^-1(phi_j), d/dtheta_k = -Jr^-1(phi_j) (R_k^T R_j)^T
        Jinv = so3_right_jacobian_inv(phi_n)                           # (m, J, 3, 3)
        for j in range(J):
            cj = cw[..., j][..., None, None]
            H_rot = H_rot - (Hphi @ (Jinv[:, j] @ np.swapaxes(D[:, j], -1, -2))[:, None]) * cj
            neighbours.append((Hphi @ Jinv[:, j][:, None]) * cj)
        dphi = np.einsum("mcj,mji->mci", dw, phi_n)
    else:
        neighbours = [np.zeros_like(H_rot)] * J
        dphi = np.broadcast_to(w[:, None, :], phi.shape)
    pose_n = {}
    for j, name in enumerate(NEIGHBOUR_SLOTS[:J]):
        if want(name):
            Hj_pos = -(GuEtRt @ R_n[:, j][:, None]) * cw[..., j][..., None, None]
            pose_n[name] = np.concatenate([neighbours[j], Hj_pos], -1).reshape(m, d, 6)
    H_ro = None
    if want("readout"):
        dydtau = -np.einsum("mcj,mji->mci", dw, dp)
        du_dtau = np.einsum("mcij,mcj->mci", Et, np.einsum("mji,mcj->mci", R_k, dydtau))
        H_ro = ((np.einsum("mcij,mcj->mci", Gu, du_dtau) + np.einsum("mcij,mcj->mci", Hphi, dphi))
                * rho[..., None]).reshape(m, d, 1)
    jac = LandmarkJacobians(
        pose=np.concatenate([H_rot, H_pos], -1).reshape(m, d, 6),
        misalignment=(G @ skew(X_C)).reshape(m, d, 3) if want("misalignment") else None,
        landmark_yaw=(np.einsum("mcij,mcj->mci", GuEtRt, np.cross(_EZ, offs)).reshape(m, d, 1)
                      if want("landmark_yaw") else None),
        landmark=GuEtRt.reshape(m, d, 3) if want("landmark") else None,
        readout=H_ro,
        intrinsics=None if Hk is None else Hk.reshape(m, d, len(INTRINSICS)), **pose_n)
    return e, jac


def rae_error(R_L_B, p_L, p_landmark_L, z_rae, jacobians: bool = True):
    """One RAE factor without calibration: ``(e (3,), H_pose (3, 6), H_landmark (3, 3))``."""
    one = np.zeros((1, 3))
    e, J = landmark_error("rae", np.asarray(R_L_B, float)[None], np.asarray(p_L, float)[None], one[:, None],
                          np.eye(3)[None, None], np.zeros((1, 1)), np.zeros((1, 1)), 0.0, one,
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
