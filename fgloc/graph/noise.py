"""Noise models of the smoother's factors, built in one place.

Pure numpy functions give the covariances (testable on their own); the ``*_model`` helpers
wrap them as ``gtsam.noiseModel`` objects, robust where configured.  Pose3 tangent order is
[rotation, translation] (GTSAM); rotation perturbations are right (body-frame) ones.
"""
from __future__ import annotations

import math

import gtsam
import numpy as np

from fgloc import camera as camera_model
from fgloc.frames import R_FRD_FLU
from fgloc.graph.factors import skew
from fgloc.models import MeasurementNoise, measurement_noise, rae_jacobian


# --------------------------------------------------------------------------- attitude
def euler_rate_matrix(roll, pitch) -> np.ndarray:
    """W (3, 3) with ``omega_B = W d[roll, pitch, yaw]`` for Z-Y-X Euler angles: the body-frame
    (right) rotation perturbation caused by small changes of roll, pitch, yaw."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    return np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])


def attitude_prior_covariance(rpy_ned, attitude_sigma) -> np.ndarray:
    """Covariance (3, 3) of the autopilot attitude in the FLU body tangent space.

    ``rpy_ned`` : autopilot roll, pitch, yaw (FRD in NED), rad; ``attitude_sigma`` : 1-sigma of
    the autopilot's (yaw, pitch, roll), rad (the order of ``models.ProcessNoise``).  Independent
    Euler noise maps through the Euler-rate matrix into FRD body rates, then into FLU
    (R_FLU_FRD = diag(1, -1, -1)); O_LA (a rotation about Up) does not change it.
    """
    s_yaw, s_pitch, s_roll = (float(s) for s in attitude_sigma)
    E = R_FRD_FLU.T @ euler_rate_matrix(rpy_ned[0], rpy_ned[1])        # FRD body rates -> FLU
    return E @ np.diag([s_roll**2, s_pitch**2, s_yaw**2]) @ E.T


def euler_covariance(R_L_B, rot_cov) -> np.ndarray:
    """(roll, pitch, yaw) covariance (3, 3) of R_L_B from its body-tangent covariance (3, 3)."""
    pitch = -math.asin(max(-1.0, min(1.0, R_L_B[2, 0])))
    roll = math.atan2(R_L_B[2, 1], R_L_B[2, 2])
    Winv = np.linalg.inv(euler_rate_matrix(roll, pitch))
    return Winv @ rot_cov @ Winv.T


# --------------------------------------------------------------------------- velocity
def velocity_between_sigma(delta: float, velocity_sigma, min_sigma: float = 0.0) -> np.ndarray:
    """Position-change sigma (3,) in L over ``delta`` seconds: ``sigma_v * delta`` (eq. 4.17)."""
    return np.maximum(np.asarray(velocity_sigma, float) * float(delta), min_sigma)


# --------------------------------------------------------------------------- landmarks
def thesis_rae_covariance(rae, noise: MeasurementNoise) -> np.ndarray:
    """Diagonal RAE covariance (3, 3) of the thesis (eq. 4.33-4.34) at the measured range."""
    return measurement_noise(noise, rae[0])


def pnp_translation_covariance(p_C, R_C_lm, corners_own, K, dist, pixel_sigma: float,
                               model: str = "plumb_bob") -> np.ndarray:
    """First-order covariance (3, 3) of a PnP estimate of corner 0 in C (metres^2).

    The landmark pose in C is (R_C_lm, p_C); its corners ``X_i = R_C_lm c_i + p_C``
    (``corners_own`` (n, 3) in the landmark's own axes).  With isotropic pixel noise of
    ``pixel_sigma`` px on every corner, the maximum-likelihood pose (what solvePnP minimises)
    has covariance ``sigma^2 (J^T J)^-1``, J the (2n, 6) Jacobian of the projections w.r.t. a
    [rotation, translation] perturbation; the translation block is returned.
    """
    return pnp_translation_covariance_batch(np.asarray(p_C, float)[None], np.asarray(R_C_lm, float)[None],
                                            corners_own, K, dist, pixel_sigma, model)[0]


def pnp_translation_covariance_batch(p_C, R_C_lm, corners_own, K, dist, pixel_sigma: float,
                                     model: str = "plumb_bob") -> np.ndarray:
    """:func:`pnp_translation_covariance` for m detections at once: p_C (m, 3), R_C_lm
    (m, 3, 3) -> (m, 3, 3)."""
    p_C = np.asarray(p_C, float)
    m, n = len(p_C), len(corners_own)
    RC = np.einsum("mij,nj->mni", np.asarray(R_C_lm, float), np.asarray(corners_own, float))   # R c_i
    X = (RC + p_C[:, None, :]).reshape(-1, 3)
    Jp = camera_model.project_jacobian(X, camera_model.Lens(K, dist, model)).reshape(m, n, 2, 3)
    # dX_i = -[R c_i]x dtheta + dt   (left perturbation R <- Exp(dtheta) R)
    J = np.concatenate([-Jp @ skew(RC), Jp], axis=3).reshape(m, 2 * n, 6)
    cov6 = np.linalg.inv(np.swapaxes(J, 1, 2) @ J) * pixel_sigma**2
    return cov6[:, 3:, 3:]


def propagated_rae_covariance(v_B, cov_v_B) -> np.ndarray:
    """RAE covariance (3, 3) from a body-frame vector and its covariance: J Sigma J^T."""
    J = rae_jacobian(v_B)
    return J @ cov_v_B @ J.T


# --------------------------------------------------------------------------- gtsam models
def gaussian_model(cov) -> gtsam.noiseModel.Base:
    """A full-covariance Gaussian noise model."""
    return gtsam.noiseModel.Gaussian.Covariance(np.asarray(cov, float))


def robust_model(base, kernel: str, k: float):
    """Wrap ``base`` in ``noiseModel.Robust`` with a Huber or Cauchy kernel (``none``: as is)."""
    if kernel == "none":
        return base
    if kernel == "huber":
        est = gtsam.noiseModel.mEstimator.Huber.Create(k)
    elif kernel == "cauchy":
        est = gtsam.noiseModel.mEstimator.Cauchy.Create(k)
    else:
        raise ValueError(f"robust_model: unknown kernel {kernel!r}")
    return gtsam.noiseModel.Robust.Create(est, base)


# --------------------------------------------------------------------------- telemetry samples
def interpolation_weights(t_tel, t) -> tuple[np.ndarray, np.ndarray]:
    """Indices (n, 2) and weights (n, 2) of the two telemetry samples that linear
    interpolation (and, to first order, slerp) combines at times ``t`` (n,)."""
    t_tel = np.asarray(t_tel, float)
    t = np.atleast_1d(np.asarray(t, float))
    j = np.clip(np.searchsorted(t_tel, t, side="right") - 1, 0, len(t_tel) - 2)
    s = np.clip((t - t_tel[j]) / (t_tel[j + 1] - t_tel[j]), 0.0, 1.0)
    return np.stack([j, j + 1], -1), np.stack([1.0 - s, s], -1)


def trapezoid_weights(t_tel, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample indices (m,) and weights (m,) with ``integral_a^b v dt = sum_i w_i v_i`` for the
    piecewise-linear interpolant of samples v_i at ``t_tel`` (what ``align.integrate_velocity``
    computes).  With white sample noise of sigma, the integral's sigma is
    ``sigma * sqrt(sum w_i^2)``."""
    t_tel = np.asarray(t_tel, float)
    inner = np.flatnonzero((t_tel > a) & (t_tel < b))
    knots = np.concatenate([[a], t_tel[inner], [b]])
    idx, wts = interpolation_weights(t_tel, knots)
    h = np.diff(knots)
    w = np.zeros(len(t_tel))
    for k in range(len(h)):                     # segment k: 0.5 h (v(knot k) + v(knot k+1))
        for end in (k, k + 1):
            np.add.at(w, idx[end], 0.5 * h[k] * wts[end])
    nz = np.flatnonzero(w)
    return nz, w[nz]
