"""The filter class against a linear Kalman filter written here (to 1e-9), with sequential
updates, prediction-only steps, gating and the injected per-call models."""
import numpy as np
import pytest

from ukf_baseline.sigma_points import ScaledSigmaPoints
from ukf_baseline.ukf import UnscentedKalmanFilter


class LinearKF:
    """Textbook linear Kalman filter (Thrun Table 3.1)."""

    def __init__(self, x, P):
        self.x, self.P = x.copy(), P.copy()

    def predict(self, F, Q, u=None):
        self.x = F @ self.x + (0 if u is None else u)
        self.P = F @ self.P @ F.T + Q

    def update(self, z, H, R):
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (z - H @ self.x)
        self.P = (np.eye(len(self.x)) - K @ H) @ self.P


@pytest.mark.parametrize("vectorized", [False, True])
def test_equals_linear_kalman_filter(vectorized):
    rng = np.random.default_rng(4)
    n = 7                                               # the thesis's dimension and sigma-point scaling
    F = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    Ha, Hb = rng.normal(size=(3, n)), rng.normal(size=(3, n))
    Q = np.diag(rng.uniform(0.01, 0.1, n))
    R1, R2 = np.diag(rng.uniform(0.1, 0.5, 3)), np.diag(rng.uniform(0.1, 0.5, 3))
    x0 = rng.normal(size=n)
    P0 = np.eye(n) * 0.5
    x_true = x0.copy()

    def fx(x, u):
        return x @ F.T + u if vectorized else F @ x + u

    def hx(x, H):
        return x @ H.T if vectorized else H @ x

    ukf = UnscentedKalmanFilter(n, 3, fx, hx, ScaledSigmaPoints(n, 1.08, 2.0, 0.0), vectorized=vectorized)
    ukf.x, ukf.P = x0.copy(), P0.copy()
    kf = LinearKF(x0, P0)
    for k in range(25):
        u = 0.1 * rng.normal(size=n)
        x_true = F @ x_true + u + rng.multivariate_normal(np.zeros(n), Q)
        ukf.predict(Q=Q, u=u)
        kf.predict(F, Q, u)
        assert np.allclose(ukf.x, kf.x, atol=1e-9) and np.allclose(ukf.P, kf.P, atol=1e-9)
        if k % 5 == 4:
            continue                                    # prediction only: no measurement this step
        for H, R in ((Ha, R1), (Hb, R2)):               # two sequential updates per prediction
            z = H @ x_true + rng.multivariate_normal(np.zeros(3), R)
            assert ukf.update(z, R=R, H=H)
            kf.update(z, H, R)
            assert np.allclose(ukf.x, kf.x, atol=1e-9) and np.allclose(ukf.P, kf.P, atol=1e-9)
    assert np.allclose(ukf.P, ukf.P.T)


def test_gate_skips_outlier_and_keeps_state():
    n = 2
    ukf = UnscentedKalmanFilter(n, 1, lambda x: x, lambda x: x[:1], ScaledSigmaPoints(n, 1.08, 2.0, 0.0))
    ukf.x, ukf.P = np.zeros(2), np.eye(2)
    x_before, P_before = ukf.x.copy(), ukf.P.copy()
    assert not ukf.update(np.array([10.0]), R=np.eye(1), gate=9.0)   # innovation 10, S = 2 -> d2 = 50
    assert ukf.mahalanobis == pytest.approx(50.0)
    assert np.array_equal(ukf.x, x_before) and np.array_equal(ukf.P, P_before)
    assert ukf.update(np.array([1.0]), R=np.eye(1), gate=9.0)
    assert ukf.x[0] == pytest.approx(0.5) and ukf.P[0, 0] == pytest.approx(0.5)


def test_prediction_only_grows_covariance():
    n = 3
    ukf = UnscentedKalmanFilter(n, 3, lambda x: x, lambda x: x, ScaledSigmaPoints(n, 1.08, 2.0, 0.0))
    ukf.P = np.eye(n) * 0.01
    traces = []
    for _ in range(5):
        ukf.predict(Q=np.eye(n) * 0.001)
        traces.append(np.trace(ukf.P))
    assert np.allclose(np.diff(traces), 0.003)


def test_dimension_mismatch():
    with pytest.raises(ValueError, match="dim_x"):
        UnscentedKalmanFilter(3, 1, None, None, ScaledSigmaPoints(2, 1.0, 2.0, 0.0))
