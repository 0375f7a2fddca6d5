"""Scaled sigma points and weights (thesis eq. 6.13-6.18, 6.37) against hand-computed values
and the moments they must reproduce."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ukf_baseline.sigma_points import ScaledSigmaPoints, scaled_weights


def test_thesis_parameters_hand_computed():
    pts = ScaledSigmaPoints(7, alpha=1.08, beta=2.0, kappa=0.0)
    lam = 1.08**2 * 7 - 7                       # eq. 6.37 by hand: 1.1648 (the thesis prints 1.168)
    assert pts.lambda_ == pytest.approx(1.1648, abs=1e-12) and pts.lambda_ == pytest.approx(lam)
    assert pts.num_sigmas() == 15
    assert pts.gamma == pytest.approx(np.sqrt(8.1648))
    assert pts.Wm[0] == pytest.approx(1.1648 / 8.1648)
    assert pts.Wc[0] == pytest.approx(1.1648 / 8.1648 + (1 - 1.08**2 + 2.0))
    assert np.allclose(pts.Wm[1:], 1 / (2 * 8.1648)) and np.allclose(pts.Wc[1:], 1 / (2 * 8.1648))


@settings(deadline=None, max_examples=30)
@given(n=st.integers(1, 9), alpha=st.floats(0.05, 2.0), beta=st.floats(0.0, 3.0), kappa=st.floats(0.0, 3.0))
def test_mean_weights_sum_to_one(n, alpha, beta, kappa):
    Wm, Wc = scaled_weights(n, alpha, beta, kappa)
    assert Wm.shape == Wc.shape == (2 * n + 1,)
    assert np.sum(Wm) == pytest.approx(1.0, abs=1e-9)
    assert np.sum(Wc) == pytest.approx(1.0 + 1.0 - alpha**2 + beta, abs=1e-9)   # Wc[0] carries the extra term


@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 8))
def test_sigma_points_reproduce_mean_and_covariance(seed, n):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    P = A @ A.T + 0.1 * np.eye(n)
    x = rng.normal(size=n)
    pts = ScaledSigmaPoints(n, 1.08, 2.0, 0.0)
    s = pts.sigma_points(x, P)
    assert s.shape == (2 * n + 1, n) and np.array_equal(s[0], x)
    assert np.allclose(pts.Wm @ s, x, atol=1e-12)
    d = s - x
    assert np.allclose((d * pts.Wc[:, None]).T @ d, P, atol=1e-10)
    # symmetric about the mean (eq. 6.14 / 6.15)
    assert np.allclose(s[1:n + 1] - x, -(s[n + 1:] - x))


def test_bad_arguments_raise_value_error():
    with pytest.raises(ValueError, match="alpha"):
        scaled_weights(3, 0.0, 2.0, 0.0)
    with pytest.raises(ValueError, match="n"):
        scaled_weights(0, 1.0, 2.0, 0.0)
    with pytest.raises(ValueError, match="shapes"):
        ScaledSigmaPoints(3, 1.0, 2.0, 0.0).sigma_points(np.zeros(2), np.eye(3))
