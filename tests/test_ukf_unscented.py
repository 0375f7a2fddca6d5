"""The unscented transform against exact moments: linear maps, a quadratic, and angles that
wrap at +-pi (where a plain mean fails)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ukf_baseline.sigma_points import ScaledSigmaPoints
from ukf_baseline.unscented import angle_aware_mean, angle_aware_residual, cross_covariance, unscented_transform


@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 7), m=st.integers(1, 5))
def test_linear_map_mean_and_covariance_exact(seed, n, m):
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(n, n))
    P = B @ B.T + 0.05 * np.eye(n)
    x = rng.normal(size=n)
    A, b = rng.normal(size=(m, n)), rng.normal(size=m)
    N = np.diag(rng.uniform(0.1, 1.0, m))
    pts = ScaledSigmaPoints(n, 1.08, 2.0, 0.0)
    s = pts.sigma_points(x, P)
    y = s @ A.T + b
    mean, cov = unscented_transform(y, pts.Wm, pts.Wc, noise_cov=N)
    assert np.allclose(mean, A @ x + b, atol=1e-10)
    assert np.allclose(cov, A @ P @ A.T + N, atol=1e-9)
    Pxy = cross_covariance(s, x, y, mean, pts.Wc)
    assert np.allclose(Pxy, P @ A.T, atol=1e-9)


def test_quadratic_mean_is_exact():
    # E[x^2] = mu^2 + sigma^2 for a Gaussian; the UT captures it exactly for any alpha
    mu, sigma = 0.7, 0.3
    pts = ScaledSigmaPoints(1, 1.08, 2.0, 0.0)
    s = pts.sigma_points(np.array([mu]), np.array([[sigma**2]]))
    mean, _ = unscented_transform(s**2, pts.Wm, pts.Wc)
    assert mean[0] == pytest.approx(mu**2 + sigma**2, rel=1e-12)


def test_angle_aware_mean_across_pi():
    # a Gaussian angle at pi - 0.01 rad, sigma 0.05: its sigma points straddle +-pi once wrapped
    x = np.array([np.pi - 0.01, 2.0])
    P = np.diag([0.05**2, 0.1**2])
    pts = ScaledSigmaPoints(2, 1.08, 2.0, 0.0)
    s = pts.sigma_points(x, P)
    s[:, 0] = (s[:, 0] + np.pi) % (2 * np.pi) - np.pi           # what a model returning wrapped angles gives
    assert s[:, 0].min() < 0 < s[:, 0].max()
    mean, cov = unscented_transform(s, pts.Wm, pts.Wc, mean_fn=angle_aware_mean([0]), residual_fn=angle_aware_residual([0]))
    assert mean[0] == pytest.approx(np.pi - 0.01, abs=1e-9) and mean[1] == pytest.approx(2.0)
    assert np.allclose(cov, P, atol=1e-10)
    plain, plain_cov = unscented_transform(s, pts.Wm, pts.Wc)
    assert abs(plain[0] - (np.pi - 0.01)) > 1.0 and plain_cov[0, 0] > 1.0   # the naive mean is wrong


def test_angle_residual_wraps_only_angle_entries():
    r = angle_aware_residual([1])
    d = r(np.array([[7.0, np.pi - 0.1]]), np.array([0.0, -np.pi + 0.1]))
    assert d[0, 0] == pytest.approx(7.0) and d[0, 1] == pytest.approx(-0.2)
