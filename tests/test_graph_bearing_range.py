"""The RAE landmark factor's optimum against a graph of GTSAM's own BearingRangeFactor3D on
the same noisy data: the two solutions agree within 1 mm."""
from __future__ import annotations

import gtsam
import numpy as np

from fgloc.frames import euler_zyx_to_matrix
from fgloc.graph import factors as F
from fgloc.graph.keys import L, X
from fgloc.models import cartesian_to_rae, rae_jacobian


def test_rae_factor_optimum_matches_bearing_range_factor_3d():
    rng = np.random.default_rng(3)
    landmarks = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [1.0, 1.5, 0.0], [0.0, 2.0, 0.0]])
    sigma_b, sigma_r = 2e-3, 5e-3                     # bearing (rad) and range (m) noise
    poses = [gtsam.Pose3(gtsam.Rot3(euler_zyx_to_matrix(rng.normal(0, 0.05), rng.normal(0, 0.05),
                                                        rng.uniform(-np.pi, np.pi))),
                         np.array([rng.uniform(0, 1), rng.uniform(0, 2), rng.uniform(1.5, 3.0)])) for _ in range(6)]
    g_rae, g_br = gtsam.NonlinearFactorGraph(), gtsam.NonlinearFactorGraph()
    init = gtsam.Values()
    for j, lm in enumerate(landmarks):               # landmarks known: tight priors in the BR graph
        init.insert(L(j), lm)
        g_br.add(gtsam.PriorFactorPoint3(L(j), lm, gtsam.noiseModel.Isotropic.Sigma(3, 1e-9)))
    for i, pose in enumerate(poses):
        init.insert(X(i), pose.retract(rng.normal(0, 0.05, 6)))
        for j, lm in enumerate(landmarks):
            v_B = pose.transformTo(lm)
            r = np.linalg.norm(v_B)
            u = v_B / r
            # the same noise for both: bearing perpendicular to u, range along it
            cov_v = sigma_b**2 * r**2 * (np.eye(3) - np.outer(u, u)) + sigma_r**2 * np.outer(u, u)
            v_noisy = v_B + rng.multivariate_normal(np.zeros(3), cov_v)
            J = rae_jacobian(v_noisy)
            g_rae.add(F.rae_factor(gtsam.noiseModel.Gaussian.Covariance(J @ cov_v @ J.T), X(i),
                                   cartesian_to_rae(v_noisy), p_landmark_L=lm))
            rn = np.linalg.norm(v_noisy)
            g_br.add(gtsam.BearingRangeFactor3D(X(i), L(j), gtsam.Unit3(v_noisy / rn), rn,
                                                gtsam.noiseModel.Diagonal.Sigmas(np.array([sigma_b, sigma_b, sigma_r]))))
    init_rae = gtsam.Values()
    for i in range(len(poses)):
        init_rae.insert(X(i), init.atPose3(X(i)))
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-12)
    sol_rae = gtsam.LevenbergMarquardtOptimizer(g_rae, init_rae, params).optimize()
    sol_br = gtsam.LevenbergMarquardtOptimizer(g_br, init, params).optimize()
    for i, pose in enumerate(poses):
        a, b = sol_rae.atPose3(X(i)), sol_br.atPose3(X(i))
        assert np.linalg.norm(a.translation() - b.translation()) < 1e-3
        assert np.linalg.norm(gtsam.Rot3.Logmap(a.rotation().between(b.rotation()))) < 1e-3
        # and both moved off the truth (the data are noisy; the test compares optima, not truth)
        assert np.linalg.norm(a.translation() - pose.translation()) > 1e-5
