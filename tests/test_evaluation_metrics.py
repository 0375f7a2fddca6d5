"""Metrics on hand-computed cases, NEES of calibrated Gaussian samples, chi-square quantiles."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fgloc.evaluation import metrics as m
from fgloc.frames import rot_x, rot_z
from fgloc.trajectory import Trajectory


# --------------------------------------------------------------------------- association
def test_associate_nearest_hand_case():
    t_ref = np.array([0.0, 1.0, 2.0, 3.0])
    t_est = np.array([0.004, 1.02, 2.0, 2.995, 5.0])
    i_ref, i_est = m.associate(t_ref, t_est, max_dt=0.01)
    assert i_ref.tolist() == [0, 2, 3]
    assert i_est.tolist() == [0, 2, 3]


def test_associate_tie_goes_to_earlier_and_long_side_reused():
    # one estimate exactly between two reference stamps: the earlier wins (evo's rule)
    i_ref, i_est = m.associate(np.array([0.0, 1.0]), np.array([0.5]), max_dt=0.5)
    assert (i_ref.tolist(), i_est.tolist()) == ([0], [0])
    # the shorter side drives: both close estimate stamps map onto the one reference stamp
    i_ref, i_est = m.associate(np.array([1.0]), np.array([0.999, 1.002, 7.0]), max_dt=0.01)
    assert (i_ref.tolist(), i_est.tolist()) == ([0], [0])
    i_ref, i_est = m.associate(np.array([0.0, 0.999, 1.002]), np.array([1.0]), max_dt=0.01)
    assert (i_ref.tolist(), i_est.tolist()) == ([1], [0])
    i_ref, i_est = m.associate(np.array([1.0, 1.0, 2.0]), np.array([0.0, 1.0, 1.0, 2.0]), max_dt=0.01)
    # reference drives (3 < 4 stamps); a repeated stamp finds the later of two equal
    # partners (searchsorted right, then the tie goes to the lower neighbour), reused twice
    assert i_ref.tolist() == [0, 1, 2] and i_est.tolist() == [2, 2, 3]


def test_associate_offset_and_bad_input():
    i_ref, i_est = m.associate(np.array([10.0, 11.0]), np.array([0.0, 1.0]), max_dt=0.01, offset=10.0)
    assert i_ref.tolist() == [0, 1]
    with pytest.raises(ValueError, match="sorted"):
        m.associate(np.array([1.0, 0.0]), np.array([0.0]))


@settings(deadline=None, max_examples=25)
@given(st.lists(st.floats(0, 20, allow_nan=False), min_size=1, max_size=40),
       st.lists(st.floats(0, 20, allow_nan=False), min_size=1, max_size=40),
       st.floats(0.0, 1.0))
def test_associate_matches_evo_matching_time_indices(a, b, max_dt):
    from evo.core import sync
    t_ref, t_est = np.sort(a), np.sort(b)
    if len(t_est) > len(t_ref):
        exp_ref, exp_est = sync.matching_time_indices(t_ref, t_est, max_dt)
    else:
        exp_est, exp_ref = sync.matching_time_indices(t_est, t_ref, max_dt)
    i_ref, i_est = m.associate(t_ref, t_est, max_dt=max_dt)
    assert i_ref.tolist() == list(exp_ref) and i_est.tolist() == list(exp_est)


def test_associate_interpolate_hand_case():
    t_ref = np.array([0.0, 1.0, 2.0])
    p_ref = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]])
    i_ref, i_est = m.associate(t_ref, np.array([-0.5, 0.5, 1.0, 1.25, 2.5]), max_dt=1.0, interpolate=True)
    assert i_est.tolist() == [1, 2, 3]
    np.testing.assert_allclose(i_ref, [0.5, 1.0, 1.25])
    np.testing.assert_allclose(m.interpolate_positions(p_ref, i_ref), [[0.5, 0, 0], [1, 0, 0], [1, 0.5, 0]])
    # a gap wider than 2 max_dt is not bridged
    _, i_est = m.associate(t_ref, np.array([0.5]), max_dt=0.4, interpolate=True)
    assert i_est.size == 0


def test_interpolate_rotations_is_slerp():
    R = rot_z(np.array([0.0, np.pi / 2]))
    np.testing.assert_allclose(m.interpolate_rotations(R, np.array([0.5, 0.25])),
                               rot_z(np.array([np.pi / 4, np.pi / 8])), atol=1e-12)


# --------------------------------------------------------------------------- basic errors
def test_mae_rmse_hand_case():
    err = np.array([[1.0, -2.0, 0.0], [-3.0, 2.0, 4.0]])
    np.testing.assert_allclose(m.mean_absolute_error(err), [2.0, 2.0, 2.0])
    np.testing.assert_allclose(m.rmse(err), [math.sqrt(5.0), 2.0, math.sqrt(8.0)])
    np.testing.assert_allclose(m.mean_absolute_error(err, np.array([False, True])), [3.0, 2.0, 4.0])
    assert m.rmse(np.array([3.0, 4.0])) == pytest.approx(math.sqrt(12.5))
    np.testing.assert_allclose(m.position_errors(np.zeros((2, 3)), err), err)


def test_orientation_error_and_euler_errors():
    R_ref = rot_z(np.radians([30.0, 179.0]))
    R_est = R_ref @ rot_x(np.radians([5.0, 0.0]))
    np.testing.assert_allclose(m.orientation_error_deg(R_ref, R_est), [5.0, 0.0], atol=1e-10)
    # yaw 179 -> -179 is a 2 degree error, not 358 (wrapped), in column 2 (roll, pitch, yaw)
    e = m.euler_errors_deg(rot_z(np.radians([179.0])), rot_z(np.radians([-179.0])))
    np.testing.assert_allclose(e, [[0.0, 0.0, 2.0]], atol=1e-9)
    e = m.euler_errors_deg(np.eye(3)[None], rot_x(np.radians([-4.0])))
    np.testing.assert_allclose(e, [[-4.0, 0.0, 0.0]], atol=1e-9)
    # tiny angles stay accurate (arccos of the trace would lose them)
    assert m.orientation_error_deg(np.eye(3)[None], rot_z(np.array([1e-9])))[0] == pytest.approx(np.degrees(1e-9), rel=1e-6)


def test_error_stats_hand_case():
    s = m.error_stats(np.array([3.0, 4.0, np.nan]))
    assert (s.n, s.mean, s.median, s.min, s.max, s.sse) == (2, 3.5, 3.5, 3.0, 4.0, 25.0)
    assert s.rmse == pytest.approx(math.sqrt(12.5)) and s.std == pytest.approx(0.5)


def test_ape_constant_offset():
    rng = np.random.default_rng(0)
    p_ref = rng.normal(size=(50, 3))
    p_est = p_ref + np.array([0.1, 0.0, 0.0])
    assert m.ape(p_ref, p_est).rmse == pytest.approx(0.1)
    a = m.ape(p_ref, p_est, align="se3")
    assert a.rmse < 1e-12
    np.testing.assert_allclose(a.alignment.t, [-0.1, 0.0, 0.0], atol=1e-12)
    mask = np.arange(50) < 10
    assert m.ape(p_ref, p_est, mask=mask).stats.n == 10


def test_relative_error_hand_case():
    # reference moves 1 m per frame along x, estimate 1.1 m: every 1-frame RPE is 0.1 m
    p_ref = np.stack([np.arange(6.0), np.zeros(6), np.zeros(6)], 1)
    p_est = 1.1 * p_ref
    r = m.relative_error(p_ref, p_est, 1, "frames")
    np.testing.assert_allclose(r.translation_errors, 0.1, atol=1e-12)
    assert r.pairs.tolist() == [[0, 1], [1, 2], [2, 3], [3, 4], [4, 5]]
    r = m.relative_error(p_ref, p_est, 2.0, "m", pairs_from="ref")
    assert r.pairs.tolist() == [[0, 2], [2, 4]]
    np.testing.assert_allclose(r.translation_errors, 0.2, atol=1e-12)
    r = m.relative_error(p_ref, p_est, 1.5, "s", t=np.arange(6.0) * 0.5)
    assert r.pairs.tolist() == [[0, 3]]
    np.testing.assert_allclose(r.translation_errors, 0.3, atol=1e-12)
    # a yawed estimate body makes the relative error rotate into the body frame: the same
    # displacement seen from a body yawed by 90 deg differs by the displacement itself
    R_est = np.broadcast_to(rot_z(np.pi / 2), (6, 3, 3))
    r = m.relative_error(p_ref, p_ref, 1, "frames", R_ref=np.broadcast_to(np.eye(3), (6, 3, 3)), R_est=R_est)
    np.testing.assert_allclose(r.translation_errors, math.sqrt(2.0), atol=1e-12)
    np.testing.assert_allclose(r.rotation_errors_deg, 0.0, atol=1e-9)


# --------------------------------------------------------------------------- consistency
def _random_spd(rng, n, d):
    A = rng.normal(size=(n, d, d))
    return A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(d)


def test_nees_of_calibrated_gaussian_is_its_dimension():
    rng = np.random.default_rng(42)
    n, d = 20000, 3
    P = _random_spd(rng, n, d)
    e = np.einsum("nij,nj->ni", np.linalg.cholesky(P), rng.normal(size=(n, d)))
    q = m.nees(e, P)
    assert abs(q.mean() - d) < 0.1                 # sd of the mean: sqrt(2 d / n) = 0.017
    assert abs(q.var() - 2 * d) < 0.6              # chi-square variance 2 d
    # an over-confident estimator (covariance 4x too small) shows NEES 4x too large
    assert abs(m.nees(e, P / 4.0).mean() - 4 * d) < 0.4
    # per-axis share inside 3 sigma of a Gaussian is 0.9973
    sig = np.sqrt(np.diagonal(P, axis1=1, axis2=2))
    np.testing.assert_allclose(m.share_inside_3sigma(e, sig), 0.9973, atol=0.002)


def test_nees_hand_case_and_nan():
    q = m.nees(np.array([[1.0, 2.0], [np.nan, 0.0]]), np.array([np.diag([1.0, 4.0]), np.eye(2)]))
    assert q[0] == pytest.approx(2.0) and np.isnan(q[1])
    # a singular covariance gives NaN for its row only: 1^2/1 + 2^2/4 = 2 beside it
    q = m.nees(np.array([[1.0, 2.0], [1.0, 0.0]]), np.array([np.diag([1.0, 4.0]), np.zeros((2, 2))]))
    assert q[0] == pytest.approx(2.0) and np.isnan(q[1])
    assert m.share_inside_3sigma(np.array([[0.5], [4.0], [np.nan]]), np.ones((3, 1))).tolist() == [0.5]


def test_chi2_quantiles():
    assert m.chi2_ppf(0.95, 1) == pytest.approx(3.841458820694124, rel=1e-9)
    assert m.chi2_ppf(0.5, 2) == pytest.approx(2.0 * math.log(2.0), rel=1e-9)   # median of chi2(2)
    assert m.chi2_cdf(2.0 * math.log(20.0), 2) == pytest.approx(0.95, rel=1e-12)  # 1 - exp(-x/2)
    lo, hi = m.chi2_interval(3, n_runs=1)
    assert (lo, hi) == (pytest.approx(0.2157952826238981, rel=1e-8), pytest.approx(9.348403604496148, rel=1e-8))
    # the band of an average over runs: chi-square table quantiles (3 decimals) of dof * runs
    for dof, runs, q025, q975 in ((3, 50, 117.985, 185.800), (6, 20, 91.573, 152.211)):
        lo, hi = m.chi2_interval(dof, runs)
        assert lo * runs == pytest.approx(q025, abs=6e-4)
        assert hi * runs == pytest.approx(q975, abs=6e-4)


# --------------------------------------------------------------------------- trajectory vs reference
def _trajectory(t, p, cov, seen, R=None):
    n = len(t)
    return Trajectory(t=t, p_L=p, R_L_B=np.broadcast_to(np.eye(3), (n, 3, 3)).copy() if R is None else R,
                      position_cov=cov, attitude_sigma=np.full((n, 3), np.nan), o_la=0.0, o_la_sigma=0.01,
                      landmarks_in_view=seen, estimator="test")


def test_evaluate_trajectory_hand_case():
    t_ref = np.arange(0.0, 2.01, 0.01)                  # 100 Hz reference
    p_ref = np.stack([t_ref, 2 * t_ref, np.ones_like(t_ref)], 1)
    t = np.array([0.05, 0.55, 1.05, 1.55])              # estimate at 2 Hz, between samples
    err = np.array([[0.01, -0.02, 0.03], [-0.025, 0.02, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, -0.1]])
    p = np.stack([t, 2 * t, np.ones(4)], 1) + err
    cov = np.broadcast_to(np.diag([1e-4, 4e-4, 9e-4]), (4, 3, 3)).copy()
    seen = np.array([2, 3, 0, 0])
    R_ref = np.broadcast_to(np.eye(3), (len(t_ref), 3, 3))
    R = rot_z(np.radians([1.0, -1.0, 2.0, 0.0]))
    ev = m.evaluate_trajectory(_trajectory(t, p, cov, seen, R), t_ref, p_ref, R_ref, max_dt=0.01)
    np.testing.assert_allclose(ev.err, err, atol=1e-12)
    s = ev.summary
    np.testing.assert_allclose(s["mae_xyz_with_landmarks"], [0.0175, 0.02, 0.015], atol=1e-12)
    np.testing.assert_allclose(s["mae_xyz"], [0.03375, 0.01, 0.0325], atol=1e-12)
    np.testing.assert_allclose(s["mean_sigma_xyz"], [0.01, 0.02, 0.03], atol=1e-12)
    np.testing.assert_allclose(ev.nees, np.sum(err ** 2 / np.array([1e-4, 4e-4, 9e-4]), axis=1), rtol=1e-9)
    # inside 3 sigma: x 0.1 > 0.03 out; y all in; z 0.1 > 0.09 out
    np.testing.assert_allclose(s["share_inside_3sigma_xyz"], [0.75, 1.0, 0.75])
    np.testing.assert_allclose(s["mae_rpy_deg"], [0.0, 0.0, 1.0], atol=1e-9)
    assert s["pairs"] == 4 and s["pairs_with_landmarks"] == 2


def test_evaluate_trajectory_rotates_covariance_with_alignment():
    rng = np.random.default_rng(3)
    t = np.arange(40) * 0.1
    p_ref = rng.normal(size=(40, 3))
    R = rot_z(0.7)
    cov = np.broadcast_to(np.diag([1e-2, 1e-4, 1e-4]), (40, 3, 3)).copy()
    p_est = (p_ref - 1.0) @ R                          # same points expressed in a yawed frame
    ev = m.evaluate_trajectory(_trajectory(t, p_est, cov, np.ones(40, int)), t, p_ref, max_dt=1e-6,
                               interpolate=False, align="yaw")
    assert ev.ape.rmse < 1e-9
    # the estimator's x axis becomes (cos 0.7, sin 0.7) in the reference frame
    np.testing.assert_allclose(ev.sigma[0], [math.sqrt(1e-2 * math.cos(0.7) ** 2 + 1e-4 * math.sin(0.7) ** 2),
                                             math.sqrt(1e-2 * math.sin(0.7) ** 2 + 1e-4 * math.cos(0.7) ** 2), 1e-2])


def test_evaluate_trajectory_ape_with_landmarks():
    t = np.arange(4) * 0.1
    p_ref = np.zeros((4, 3))
    p = np.array([[0.3, 0, 0], [0, 0.4, 0], [0, 0, 0.0], [1.0, 0, 0]])
    cov = np.broadcast_to(np.eye(3), (4, 3, 3)).copy()
    ev = m.evaluate_trajectory(_trajectory(t, p, cov, np.array([1, 1, 0, 0])), t, p_ref, max_dt=1e-9)
    assert ev.summary["ape_rmse_with_landmarks"] == pytest.approx(math.sqrt((0.09 + 0.16) / 2))
    assert ev.summary["ape_rmse"] == pytest.approx(math.sqrt((0.09 + 0.16 + 1.0) / 4))
