"""The smoother's noise models against independent computations: chi-square quantiles (known
table values), trapezoid weights (align.integrate_velocity), the PnP covariance (Monte Carlo
through OpenCV's solvePnP), the attitude prior covariance (Monte Carlo on Euler noise), and
the IPPE two-fold ambiguity resolved with gravity."""
from __future__ import annotations

import numpy as np
import pytest

from fgloc.align import integrate_velocity
from fgloc.flight import Telemetry
from fgloc.frames import R_BODY_CAMERA_THESIS, R_L_B_from_autopilot, euler_zyx_to_matrix, matrix_to_euler_zyx, rot_z
from fgloc.graph import noise as N
from fgloc.frames import autopilot_A, dR_L_NED_do_la
from fgloc.graph.initialise import vision_attitude
from fgloc.frames import R_L_NED
from fgloc.stats import chi2_ppf
from fgloc.vision.pnp import project_landmark, solve_pnp
from tests.graph_synthetic import camera, thesis_map


@pytest.mark.parametrize("p,dof,expected", [(0.95, 1, 3.841459), (0.999, 3, 16.266236), (0.9999, 3, 21.107513),
                                            (0.95, 24, 36.415029), (0.5, 2, 1.386294)])
def test_chi2_quantile_matches_tables(p, dof, expected):
    assert chi2_ppf(p, dof) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("p,expected", [(0.001, 61.918), (0.999, 149.449)])
def test_chi2_quantile_at_many_degrees_of_freedom(p, expected):
    """The UKF's innovation windows (chi2 of 3 n): the table's 100 dof, to its 3 decimals."""
    assert chi2_ppf(p, 100) == pytest.approx(expected, abs=6e-4)


def test_o_la_derivative_of_the_ned_to_l_rotation():
    for o in (-3.1, -0.4, 0.0, 1.2, np.pi):
        num = (R_L_NED(o + 1e-7) - R_L_NED(o - 1e-7)) / 2e-7
        np.testing.assert_allclose(dR_L_NED_do_la(o), num, atol=1e-8)


def test_trapezoid_weights_reproduce_integrate_velocity():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.05, 0.15, 40))
    tel = Telemetry(t=t, v_ned=rng.normal(0, 1, (40, 3)), rpy=np.zeros((40, 3)))
    for a, b in [(t[3] + 0.01, t[5] - 0.02), (t[2] + 0.001, t[2] + 0.003), (t[10], t[20])]:
        idx, w = N.trapezoid_weights(t, a, b)
        np.testing.assert_allclose(w @ tel.v_ned[idx], integrate_velocity(tel, a, b), atol=1e-12)
        assert w.sum() == pytest.approx(b - a)


def test_pnp_translation_covariance_matches_monte_carlo():
    rng = np.random.default_rng(1)
    cam = camera()
    dist = np.array([-0.03, 0.02, 0.0, 0.0, 0.0])
    corners_own = thesis_map().corners_own()
    R_C_O = euler_zyx_to_matrix(0.05, -0.04, 0.3)
    t_C = np.array([0.2, -0.1, 1.5])   # farther, IPPE's mirror solution starts to win sometimes (heavier tails)
    sigma = 0.5
    cov = N.pnp_translation_covariance(t_C, R_C_O, corners_own, cam.K, dist, sigma)
    uv = project_landmark(R_C_O, t_C, corners_own, cam.K, dist)
    samples = np.array([solve_pnp(uv + rng.normal(0, sigma, uv.shape), corners_own, cam.K, dist).t_C
                        for _ in range(600)])
    mc = np.cov(samples.T)
    # variances within 15 % (600 samples: ~6 % sampling error), correlation of depth and x alike
    np.testing.assert_allclose(np.diag(cov), np.diag(mc), rtol=0.15)
    corr = lambda c: c[0, 2] / np.sqrt(c[0, 0] * c[2, 2])
    assert corr(cov) == pytest.approx(corr(mc), abs=0.1)


def test_attitude_prior_covariance_matches_monte_carlo():
    rng = np.random.default_rng(2)
    rpy = np.array([0.1, -0.2, 2.0])
    sig = np.array([0.01, 0.02, 0.015])                # yaw, pitch, roll
    cov = N.attitude_prior_covariance(rpy, sig)
    M = R_L_B_from_autopilot(*rpy, 0.3)
    e = []
    for _ in range(4000):
        d = rng.normal(0, 1, 3) * sig[::-1]            # roll, pitch, yaw noise
        Mn = R_L_B_from_autopilot(*(rpy + d), 0.3)
        W = M.T @ Mn
        e.append(np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / 2)
    np.testing.assert_allclose(cov, np.cov(np.array(e).T), atol=0.08 * cov.max())


def test_euler_covariance_inverts_the_rate_matrix():
    R = euler_zyx_to_matrix(0.2, -0.3, 1.0)
    W = N.euler_rate_matrix(0.2, -0.3)
    cov_e = np.diag([1e-4, 4e-4, 9e-4])
    np.testing.assert_allclose(N.euler_covariance(R, W @ cov_e @ W.T), cov_e, atol=1e-12)
    # numerically: a body perturbation W de changes the Euler angles by de
    de = np.array([1e-6, -2e-6, 1.5e-6])
    from gtsam import Rot3
    Rp = R @ Rot3.Expmap(W @ de).matrix()
    np.testing.assert_allclose(np.array(matrix_to_euler_zyx(Rp)) - np.array(matrix_to_euler_zyx(R)), de, atol=1e-10)


def test_single_landmark_ippe_ambiguity_is_resolved_with_gravity():
    """One board seen nearly fronto-parallel from 3 m with 0.5 px noise: IPPE's two solutions
    are often both plausible and the best reprojection is frequently the mirror one; the
    candidate agreeing with the autopilot's gravity direction is the right one every time."""
    from fgloc.vision.pnp import solve_pnp_candidates
    cam = camera()
    corners_own = thesis_map().corners_own()
    rpy = np.array([0.06, -0.04, 0.8])
    R_L_B = R_L_B_from_autopilot(*rpy, 0.5)
    A = autopilot_A(rpy)
    p_L = np.array([0.1, 0.15, 3.0])                     # over landmark 0 (yaw 0, at the origin)
    R_C_O = R_BODY_CAMERA_THESIS.T @ R_L_B.T
    t_C = R_BODY_CAMERA_THESIS.T @ (R_L_B.T @ -p_L)
    uv = project_landmark(R_C_O, t_C, corners_own, cam.K, cam.dist)
    ang = lambda R, Q: np.arccos(np.clip((np.trace(R.T @ Q) - 1) / 2, -1, 1))
    rng = np.random.default_rng(5)
    distinct = by_gravity = by_rms = 0
    for _ in range(60):
        noisy = uv + rng.normal(0, 0.5, uv.shape)
        cands = solve_pnp_candidates(noisy, corners_own, cam.K, cam.dist)
        Rs = [rot_z(0.0) @ c.R_C_O.T @ R_BODY_CAMERA_THESIS.T for c in cands]
        if len(Rs) < 2 or ang(Rs[0], Rs[1]) < 0.02:
            continue
        distinct += 1
        right = int(ang(Rs[1], R_L_B) < ang(Rs[0], R_L_B))
        R_est, which = vision_attitude(noisy, corners_own, 0.0, A, cam)
        by_gravity += which == right
        by_rms += right == 0
        np.testing.assert_allclose(R_est, Rs[which])
    assert distinct >= 10
    assert by_gravity == distinct
    assert by_rms < 0.8 * distinct
