"""The smoother's factors as ``gtsam.CustomFactor`` factories with analytic Jacobians.

Each factor's residual is a pure numpy function (``*_error``) returning the residual and its
Jacobians, so it can be tested on its own; the factory wraps it.  Poses are ``wTb``: R_L_B
and p_L of the FLU body in L, perturbed on the right (``R Exp(w)``, ``p + R dp``), tangent
order [rotation, translation] as in GTSAM.

- RAE landmark factor (eq. 4.22-4.27 through ``fgloc.models``), angles wrapped;
- velocity-between factor (eq. 4.13 with eq. 4.9-4.10 replaced by the spec's R_L_NED);
- attitude prior (eq. 4.14 replaced by the spec's R_L_B);
- corner reprojection factor (GTSAM's ``PinholeCameraCal3DS2``).
"""
from __future__ import annotations

import math
from typing import Callable

import gtsam
import numpy as np

from fgloc.frames import R_ENU_NED, R_FRD_FLU, euler_zyx_to_matrix
from fgloc.models import cartesian_to_rae, landmark_in_body, rae_jacobian, rae_residual

_EZ = np.array([0.0, 0.0, 1.0])


def skew(v) -> np.ndarray:
    """Cross-product matrix ``[v]x`` (3, 3) with ``[v]x u = v x u``; for v (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, float)
    if v.ndim == 1:
        return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def R_L_NED_fast(o_la: float) -> np.ndarray:
    """``frames.R_L_NED`` for one scalar angle, written out (the factors call it per
    evaluation): ``Rz(o_la)^T R_ENU_NED`` (a test checks the two agree)."""
    c, s = math.cos(o_la), math.sin(o_la)
    return np.array([[s, c, 0.0], [c, -s, 0.0], [0.0, 0.0, -1.0]])


def dR_L_NED_do(o_la: float) -> np.ndarray:
    """d R_L_NED / d o_la (3, 3)."""
    c, s = math.cos(o_la), math.sin(o_la)
    return np.array([[c, -s, 0.0], [-s, -c, 0.0], [0.0, 0.0, 0.0]])


def _Rz_T(o_la: float) -> np.ndarray:
    c, s = math.cos(o_la), math.sin(o_la)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------- RAE
def rae_error(R_L_B, p_L, p_landmark_L, z_rae, jacobians: bool = True):
    """Residual of one landmark measurement ``h(x) - z`` (3,), angles wrapped.

    Returns ``(e, H_pose (3, 6), H_landmark (3, 3))``.  With ``v_B = R^T (p_lm - p)``
    (``models.landmark_in_body``): ``dv_B/dw = [v_B]x``, ``dv_B/dp = -I`` (right
    perturbation), ``dv_B/dp_lm = R^T``; chained with ``models.rae_jacobian``.
    ``jacobians=False`` returns ``(e, None, None)``.
    """
    v_B = landmark_in_body(p_L, R_L_B, p_landmark_L)                  # eq. 4.22-4.24
    e = rae_residual(cartesian_to_rae(v_B), z_rae)                    # eq. 4.25-4.27, angles wrapped
    if not jacobians:
        return e, None, None
    J = rae_jacobian(v_B)
    H_pose = np.hstack([J @ skew(v_B), -J])
    H_lm = J @ np.asarray(R_L_B).T
    return e, H_pose, H_lm


def rae_factor(noise_model, pose_key: int, z_rae, p_landmark_L=None, landmark_key: int | None = None,
               evaluator=None):
    """RAE landmark factor on ``X(k)`` (and ``L(j)`` when the landmark is a variable).
    ``evaluator``: a :class:`fgloc.graph.vectorised.VectorisedResiduals` to register with."""
    z = np.array(z_rae, float)
    ev = evaluator
    idx = None if ev is None else ev.add_rae(pose_key, z, p_landmark_L, landmark_key)
    if landmark_key is None:
        p_lm = np.array(p_landmark_L, float)

        def error_func(this, values, H):
            if ev is not None and ev.active:
                if H is not None:
                    H[0] = ev.rae_Hp[idx]
                return ev.rae_e[idx]
            pose = values.atPose3(pose_key)
            e, Hp, _ = rae_error(pose.rotation().matrix(), pose.translation(), p_lm, z, H is not None)
            if H is not None:
                H[0] = Hp
            return e

        return gtsam.CustomFactor(noise_model, [pose_key], error_func)

    def error_func_lm(this, values, H):
        if ev is not None and ev.active:
            if H is not None:
                H[0] = ev.rae_Hp[idx]
                H[1] = ev.rae_Hl[idx]
            return ev.rae_e[idx]
        pose = values.atPose3(pose_key)
        e, Hp, Hl = rae_error(pose.rotation().matrix(), pose.translation(), values.atPoint3(landmark_key), z,
                              H is not None)
        if H is not None:
            H[0] = Hp
            H[1] = Hl
        return e

    return gtsam.CustomFactor(noise_model, [pose_key, landmark_key], error_func_lm)


# --------------------------------------------------------------------------- velocity
def velocity_between_error(p_prev_L, R_prev, p_cur_L, R_cur, o_la, delta_ned, rate_ned=None):
    """Residual ``(p_k - p_{k-1}) - R_L_NED(o_la) delta_ned`` (3,), metres.

    ``delta_ned`` is the integral of the telemetry NED velocity over the frame interval
    (``align.integrate_velocity``; eq. 4.13 for irregular spacing).  Returns
    ``(e, H_prev (3, 6), H_cur (3, 6), H_ola (3, 1), H_offset (3, 1) or None)``; ``rate_ned``
    is ``d delta_ned / d time_offset = v(t_k + dt) - v(t_{k-1} + dt)`` when the offset is a
    variable.
    """
    Rln = R_L_NED_fast(o_la)
    e = p_cur_L - p_prev_L - Rln @ delta_ned          # eq. 4.13 (R_L_NED of the spec for eq. 4.9-4.10)
    H_prev = np.zeros((3, 6))
    H_prev[:, 3:] = -R_prev
    H_cur = np.zeros((3, 6))
    H_cur[:, 3:] = R_cur
    H_ola = -(dR_L_NED_do(o_la) @ delta_ned)[:, None]
    H_off = None if rate_ned is None else -(Rln @ rate_ned)[:, None]
    return e, H_prev, H_cur, H_ola, H_off


def velocity_between_factor(noise_model, key_prev: int, key_cur: int, key_ola: int, delta_ned=None,
                            key_offset: int | None = None,
                            delta_fn: Callable[[float], tuple[np.ndarray, np.ndarray]] | None = None,
                            evaluator=None):
    """Velocity-between factor on (X(k-1), X(k), O) [and T when the time offset is estimated:
    then ``delta_fn(dt) -> (delta_ned, rate_ned)`` is called at the current offset]."""
    if key_offset is None:
        d = np.array(delta_ned, float)
        ev = evaluator
        idx = None if ev is None else ev.add_velocity(key_prev, key_cur, d)

        def error_func(this, values, H):
            if ev is not None and ev.active:
                if H is not None:
                    H[0], H[1], H[2] = ev.vel_Ha[idx], ev.vel_Hb[idx], ev.vel_Ho[idx]
                return ev.vel_e[idx]
            a, b = values.atPose3(key_prev), values.atPose3(key_cur)
            o = values.atVector(key_ola)[0]
            e, Ha, Hb, Ho, _ = velocity_between_error(a.translation(), a.rotation().matrix(),
                                                      b.translation(), b.rotation().matrix(), o, d)
            if H is not None:
                H[0], H[1], H[2] = Ha, Hb, Ho
            return e

        return gtsam.CustomFactor(noise_model, [key_prev, key_cur, key_ola], error_func)

    def error_func_off(this, values, H):
        a, b = values.atPose3(key_prev), values.atPose3(key_cur)
        o = values.atVector(key_ola)[0]
        d, rate = delta_fn(values.atVector(key_offset)[0])
        e, Ha, Hb, Ho, Ht = velocity_between_error(a.translation(), a.rotation().matrix(),
                                                   b.translation(), b.rotation().matrix(), o, d, rate)
        if H is not None:
            H[0], H[1], H[2], H[3] = Ha, Hb, Ho, Ht
        return e

    return gtsam.CustomFactor(noise_model, [key_prev, key_cur, key_ola, key_offset], error_func_off)


# --------------------------------------------------------------------------- attitude
def autopilot_R_L_B(att_ned, o_la) -> np.ndarray:
    """R_L_B measured by the autopilot (spec section 1) from its attitude ``att_ned``: either
    (roll, pitch, yaw) (3,) or the matrix R_NED_FRD (3, 3)."""
    return _Rz_T(o_la) @ autopilot_A(att_ned)


def autopilot_A(att_ned) -> np.ndarray:
    """``A = R_ENU_NED R_NED_FRD R_FRD_FLU`` (3, 3), so that the autopilot's R_L_B is
    ``Rz(o_la)^T A`` (spec section 1)."""
    att = np.asarray(att_ned, float)
    R_ned_frd = att if att.shape == (3, 3) else euler_zyx_to_matrix(att[0], att[1], att[2])
    return R_ENU_NED @ R_ned_frd @ R_FRD_FLU


def attitude_prior_error(R_L_B, o_la, rpy_ned, omega_B=None, A=None):
    """Residual ``Log(M(o_la)^T R_L_B)`` (3,), body tangent, rad, with M the autopilot's R_L_B
    (``rpy_ned``: roll, pitch, yaw (3,) or R_NED_FRD (3, 3), see :func:`autopilot_R_L_B`).

    Returns ``(e, H_pose (3, 6), H_ola (3, 1), H_offset (3, 1) or None)``:
    ``de/dw = Jr^-1(e)``; ``M(o + d) = M Exp(-d A^T e_z)`` gives ``de/do = Jr^-1(e) R^T e_z``;
    with ``omega_B`` (FLU body rate of the autopilot attitude, rad/s) a time shift gives
    ``M(t + d) = M Exp(omega_B d)`` and ``de/dt = -Jr^-1(e) R_e^T omega_B``, ``R_e = M^T R``.
    ``A`` (:func:`autopilot_A` of ``rpy_ned``) may be given precomputed.
    """
    M = _Rz_T(o_la) @ (autopilot_A(rpy_ned) if A is None else A)
    R = np.asarray(R_L_B)
    R_e = M.T @ R                                     # eq. 4.14 with the spec's R_L_B
    Jinv = np.zeros((3, 3), order="F")
    e = gtsam.Rot3.Logmap(gtsam.Rot3(R_e), Jinv)
    H_pose = np.zeros((3, 6))
    H_pose[:, :3] = Jinv
    H_ola = (Jinv @ (R.T @ _EZ))[:, None]
    H_off = None if omega_B is None else -(Jinv @ (R_e.T @ omega_B))[:, None]
    return e, H_pose, H_ola, H_off


def attitude_prior_factor(noise_model, pose_key: int, key_ola: int, rpy_ned=None, key_offset: int | None = None,
                          rpy_fn: Callable[[float], tuple[np.ndarray, np.ndarray]] | None = None,
                          evaluator=None, A=None):
    """Attitude prior on (X(k), O) [and T: ``rpy_fn(dt) -> (R_NED_FRD or rpy, omega_B)``]."""
    if key_offset is None:
        rpy = np.array(rpy_ned, float)
        A = autopilot_A(rpy) if A is None else np.asarray(A, float)
        ev = evaluator
        idx = None if ev is None else ev.add_attitude(pose_key, A)

        def error_func(this, values, H):
            if ev is not None and ev.active:
                if H is not None:
                    H[0], H[1] = ev.att_Hp[idx], ev.att_Ho[idx]
                return ev.att_e[idx]
            e, Hp, Ho, _ = attitude_prior_error(values.atPose3(pose_key).rotation().matrix(),
                                                values.atVector(key_ola)[0], rpy, A=A)
            if H is not None:
                H[0], H[1] = Hp, Ho
            return e

        return gtsam.CustomFactor(noise_model, [pose_key, key_ola], error_func)

    def error_func_off(this, values, H):
        rpy_t, omega = rpy_fn(values.atVector(key_offset)[0])
        e, Hp, Ho, Ht = attitude_prior_error(values.atPose3(pose_key).rotation().matrix(),
                                             values.atVector(key_ola)[0], rpy_t, omega)
        if H is not None:
            H[0], H[1], H[2] = Hp, Ho, Ht
        return e

    return gtsam.CustomFactor(noise_model, [pose_key, key_ola, key_offset], error_func_off)


# --------------------------------------------------------------------------- corners
def corner_error(wTb: gtsam.Pose3, bTc: gtsam.Pose3, calibration: gtsam.Cal3DS2, points_L, uv):
    """Reprojection residuals (2n,) of corners ``points_L`` (n, 3) against pixels ``uv`` (n, 2).

    The camera pose in L is ``wTb * bTc``; GTSAM's ``PinholeCameraCal3DS2.project`` gives the
    distorted pixel and its Jacobians.  Returns ``(e, H_pose (2n, 6), H_points (n, 2, 3))``:
    the pose Jacobian is w.r.t. the body pose, the point Jacobians per corner.
    """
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


def corner_factor(noise_model, pose_key: int, uv, corners_own, R_L_lm, bTc: gtsam.Pose3,
                  calibration: gtsam.Cal3DS2, p_landmark_L=None, landmark_key: int | None = None):
    """The 12 corner pixels of one detection as one reprojection factor (2n residuals) on X(k)
    [and L(j): corners ``p_lm + R_L_lm c_i``, so ``d corner / d p_lm = I``]."""
    uv = np.array(uv, float).reshape(-1, 2)
    offsets = np.asarray(corners_own, float) @ np.asarray(R_L_lm, float).T
    if landmark_key is None:
        pts = offsets + np.asarray(p_landmark_L, float)

        def error_func(this, values, H):
            e, Hp, _ = corner_error(values.atPose3(pose_key), bTc, calibration, pts, uv)
            if H is not None:
                H[0] = Hp
            return e

        return gtsam.CustomFactor(noise_model, [pose_key], error_func)

    def error_func_lm(this, values, H):
        pts = offsets + values.atPoint3(landmark_key)
        e, Hp, Hx = corner_error(values.atPose3(pose_key), bTc, calibration, pts, uv)
        if H is not None:
            H[0] = Hp
            H[1] = Hx.reshape(-1, 3)
        return e

    return gtsam.CustomFactor(noise_model, [pose_key, landmark_key], error_func_lm)


def scalar_prior_factor(key: int, mean: float, sigma: float):
    """Prior on a 1-vector variable (O_LA, time offset)."""
    return gtsam.PriorFactorVector(key, np.array([mean], float), gtsam.noiseModel.Isotropic.Sigma(1, sigma))
