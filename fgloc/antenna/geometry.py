"""The antenna measurement's geometry as pure, vectorised functions with analytic Jacobians
(spec section 6): the source's phase centre and dipole axis from the camera's pose, the AUT
frame, the spherical coordinates (r, theta, phi) and the polarisation angle psi.

Conventions: rotations perturbed on the right (``R Exp(w)``), translations ``p + dp`` in L
unless said otherwise; every function takes arrays of n cases (leading axis) and returns
values and Jacobians (n, out, in).  Only numpy here.
"""
from __future__ import annotations

import numpy as np

from fgloc.frames import rot_z, skew

#: below this horizontal distance (m) the direction is taken as straight above the AUT
#: (theta = 0, phi = 0 by convention, spec section 6)
ZENITH_RHO = 1e-9


def body_from_camera(R_L_B, M, R_bc) -> np.ndarray:
    """The airframe's orientation in L (n, 3, 3) from the camera's: the camera's orientation
    is ``R_L_C = R_L_B R_bc M`` (spec section 5: R_L_B the body as the autopilot's attitude
    reports it, M the misalignment), and the camera is rigid with the airframe at its nominal
    mounting ``R_bc`` (spec section 6), so the airframe is ``R_L_C R_bc^T = R_L_B G`` with
    ``G = R_bc M R_bc^T``."""
    G = np.asarray(R_bc, float) @ np.asarray(M, float) @ np.asarray(R_bc, float).T
    return np.asarray(R_L_B, float) @ G


def source_in_L(p_L, R_L_B, M, R_bc, t_bc, lever_arm, axis_B):
    """The source's phase centre ``s`` (n, 3) and dipole axis ``a`` (n, 3) in L, carried
    through the camera's pose and the nominal mounting (spec section 6).

    The camera centre is ``c = p_L + R_L_B t_bc`` (as the landmark factors place it); the
    airframe ``Q = R_L_B G`` (:func:`body_from_camera`); the source ``s = c + Q (l - t_bc)``
    (the lever arm ``l`` from the body origin, which lies ``t_bc`` behind the camera centre
    in the airframe), ``a = Q a_B``.

    Returns ``(s, a, J)`` with the Jacobians in ``J`` (each (n, 3, 3)):
    ``s_rot, a_rot`` by the right perturbation of R_L_B, ``s_p`` by p_L, ``s_m, a_m`` by the
    right perturbation of M, ``s_lever`` by l.  A mounting error mu (the true mounting
    ``R_bc Exp(mu)``, the camera's pose fixed) moves them by ``-s_m mu``, ``-a_m mu``.
    """
    p_L = np.asarray(p_L, float)
    R = np.asarray(R_L_B, float)
    n = len(R)
    M = np.broadcast_to(np.asarray(M, float), (n, 3, 3))
    R_bc = np.asarray(R_bc, float)
    t_bc = np.asarray(t_bc, float)
    lever = np.asarray(lever_arm, float)
    axis = np.asarray(axis_B, float)
    G = R_bc @ M @ R_bc.T
    u = np.broadcast_to(lever - t_bc, (n, 3))
    Gu = np.einsum("nij,nj->ni", G, u)
    Ga = np.einsum("nij,j->ni", G, axis) if axis.ndim == 1 else np.einsum("nij,nj->ni", G, axis)
    s = p_L + np.einsum("nij,nj->ni", R, t_bc + Gu)
    a = np.einsum("nij,nj->ni", R, Ga)
    RRbcM = R @ R_bc @ M                                      # (n, 3, 3)
    J = {
        "s_rot": -R @ skew(t_bc + Gu),                        # R Exp(w) v = R v + R [w]x v = R v - R [v]x w
        "a_rot": -R @ skew(Ga),
        "s_p": np.broadcast_to(np.eye(3), (n, 3, 3)),
        "s_m": -RRbcM @ skew(np.broadcast_to(u @ R_bc, (n, 3))),      # R_bc M Exp(dm) R_bc^T u
        "a_m": -RRbcM @ skew(np.broadcast_to(axis @ R_bc, (n, 3)) if axis.ndim == 1 else axis @ R_bc),
        "s_lever": R @ G,
    }
    return s, a, J


def aut_rotation(yaw: float) -> np.ndarray:
    """R_L_A (3, 3): the AUT frame's axes in L (x at ``yaw`` from X_L about Z_L, z = Z_L)."""
    return rot_z(float(yaw))


def to_aut(s_L, a_L, origin_L, yaw: float):
    """The source's position ``d`` and axis in the AUT frame (n, 3) each:
    ``d = R_L_A^T (s - o)``, ``a_A = R_L_A^T a``; the Jacobians are ``R_L_A^T`` (by s and a)
    and ``-R_L_A^T`` (by the AUT origin o)."""
    RT = aut_rotation(yaw).T
    d = (np.asarray(s_L, float) - np.asarray(origin_L, float)) @ RT.T
    a = np.asarray(a_L, float) @ RT.T
    return d, a, RT


def spherical(d):
    """``r, theta, phi`` (n,) of AUT-frame positions d (n, 3) (spec section 6:
    ``theta = arccos(z / r)``, ``phi = atan2(y, x)``; straight above, phi = 0) and the Jacobian
    (n, 3, 3) of (r, theta, phi) by d (the phi row zero straight above, where phi has none)."""
    d = np.asarray(d, float)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    rho2 = x * x + y * y
    rho = np.sqrt(rho2)
    r = np.sqrt(rho2 + z * z)
    theta = np.arctan2(rho, z)                # = arccos(z / r), accurate near 0 and pi
    zenith = rho < ZENITH_RHO
    phi = np.where(zenith, 0.0, np.arctan2(y, x))
    J = np.zeros((len(d), 3, 3))
    J[:, 0] = d / r[:, None]
    safe_rho = np.where(zenith, 1.0, rho)
    r2 = r * r
    J[:, 1, 0] = np.where(zenith, 0.0, z * x / (safe_rho * r2))
    J[:, 1, 1] = np.where(zenith, 0.0, z * y / (safe_rho * r2))
    J[:, 1, 2] = -rho / r2
    safe_rho2 = np.where(zenith, 1.0, rho2)
    J[:, 2, 0] = np.where(zenith, 0.0, -y / safe_rho2)
    J[:, 2, 1] = np.where(zenith, 0.0, x / safe_rho2)
    return r, theta, phi, J


def unit_vectors(theta, phi):
    """theta-hat and phi-hat (n, 3) of spec section 6."""
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    t_hat = np.stack([ct * cp, ct * sp, -st], axis=-1)
    p_hat = np.stack([-sp, cp, np.zeros_like(sp)], axis=-1)
    return t_hat, p_hat


def fold_psi(psi):
    """An angle folded into (-pi/2, pi/2] (the dipole's sign is irrelevant)."""
    psi = np.asarray(psi, float)
    return psi - np.pi * np.ceil((psi - np.pi / 2) / np.pi)


def polarisation(d, a):
    """The polarisation angle psi (n,) of a dipole of axis ``a`` (n, 3) at AUT-frame positions
    ``d`` (n, 3) (spec section 6): ``atan2(a . phi_hat, a . theta_hat)`` folded into
    (-pi/2, pi/2], and its Jacobians by d and by a (n, 3) each.

    With ``A = a . theta_hat``, ``B = a . phi_hat``: ``d theta_hat / d theta = -r_hat``,
    ``d theta_hat / d phi = cos(theta) phi_hat``, ``d phi_hat / d phi = -(sin(theta) r_hat +
    cos(theta) theta_hat)``, so ``d psi = (A dB - B dA) / (A^2 + B^2)`` through
    (theta, phi) of :func:`spherical`.  Straight above the AUT the phi row of the spherical
    Jacobian is zero (phi fixed at 0 by convention) and only the dependence on a remains.
    """
    d = np.asarray(d, float)
    a = np.asarray(a, float)
    r, theta, phi, Js = spherical(d)
    t_hat, p_hat = unit_vectors(theta, phi)
    r_hat = d / r[:, None]
    A = np.sum(a * t_hat, axis=1)
    B = np.sum(a * p_hat, axis=1)
    psi = fold_psi(np.arctan2(B, A))
    q = A * A + B * B
    q = np.where(q > 0, q, np.inf)             # a dipole along d radiates nothing there: psi undefined
    ct, st = np.cos(theta), np.sin(theta)
    dA_dtheta = -np.sum(a * r_hat, axis=1)
    dA_dphi = ct * B
    dB_dphi = -(st * np.sum(a * r_hat, axis=1) + ct * A)
    dpsi_dtheta = (-B * dA_dtheta) / q
    dpsi_dphi = (A * dB_dphi - B * dA_dphi) / q
    J_d = dpsi_dtheta[:, None] * Js[:, 1] + dpsi_dphi[:, None] * Js[:, 2]
    J_a = (A[:, None] * p_hat - B[:, None] * t_hat) / q[:, None]
    return psi, J_d, J_a


def antenna_coordinates(d, a):
    """(x, y, z, r, theta, phi, psi) (n, 7) of AUT-frame positions and axes, and the Jacobian
    (n, 7, 6) by (d, a)."""
    d = np.asarray(d, float)
    r, theta, phi, Js = spherical(d)
    psi, Jd, Ja = polarisation(d, a)
    n = len(d)
    J = np.zeros((n, 7, 6))
    J[:, 0:3, 0:3] = np.eye(3)
    J[:, 3:6, 0:3] = Js
    J[:, 6, 0:3] = Jd
    J[:, 6, 3:6] = Ja
    return np.column_stack([d, r, theta, phi, psi]), J
