"""A filterpy-like unscented Kalman filter with additive noise (thesis Table 6.1).

The class knows nothing about multi-rotors or angles: the motion function ``fx``, the
measurement function ``hx`` and the angle-aware mean / residual functions are injected.
Thesis / Thrun (Probabilistic Robotics, Table 3.4) choices, where filterpy differs:

- the measurement update re-draws sigma points from the predicted mean and covariance
  (Table 6.1 step 5) instead of reusing the propagated ones — with additive Qp the two
  differ, and sequential updates (one per landmark) need the re-draw anyway;
- the covariance update is ``P - K S K^T`` (Table 6.1 step 12), symmetrised.

Only numpy here.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ukf_baseline.sigma_points import ScaledSigmaPoints
from ukf_baseline.unscented import MeanFn, ResidualFn, _subtract, cross_covariance, unscented_transform


class UnscentedKalmanFilter:
    """Additive-noise UKF (thesis Table 6.1).

    Parameters
    ----------
    dim_x, dim_z : int
        State and (default) measurement dimensions.
    fx : callable ``fx(x, **fx_args) -> x'``
        Motion model, noise-free.  With ``vectorized=True`` it receives all sigma points at
        once, shape (2n + 1, dim_x), and must return the same shape.
    hx : callable ``hx(x, **hx_args) -> z``
        Measurement model, noise-free; vectorised like ``fx``.
    points : ScaledSigmaPoints
    x_mean_fn, z_mean_fn : callable ``(sigmas, Wm) -> mean``, optional
    residual_x, residual_z : callable ``(a, b) -> a - b``, optional
    vectorized : bool
        Whether ``fx`` and ``hx`` accept a stack of sigma points.

    Attributes
    ----------
    x : ndarray (dim_x,), P : ndarray (dim_x, dim_x)
        Current mean and covariance.
    Q : ndarray (dim_x, dim_x), R : ndarray (dim_z, dim_z)
        Default additive process / measurement noise.
    x_prior, P_prior : after :meth:`predict`; x_post, P_post : after :meth:`update`.
    y, S, K : innovation, its covariance and the gain of the last update.
    mahalanobis : float, squared Mahalanobis distance ``y^T S^-1 y`` of the last update.
    """

    def __init__(self, dim_x: int, dim_z: int, fx: Callable, hx: Callable, points: ScaledSigmaPoints,
                 x_mean_fn: MeanFn | None = None, z_mean_fn: MeanFn | None = None,
                 residual_x: ResidualFn | None = None, residual_z: ResidualFn | None = None,
                 vectorized: bool = False):
        if points.n != dim_x:
            raise ValueError(f"points: built for n={points.n}, but dim_x={dim_x}")
        self.dim_x, self.dim_z = int(dim_x), int(dim_z)
        self.fx, self.hx, self.points = fx, hx, points
        self.x_mean_fn, self.z_mean_fn = x_mean_fn, z_mean_fn
        self.residual_x = residual_x or _subtract
        self.residual_z = residual_z or _subtract
        self.vectorized = bool(vectorized)
        self.Wm, self.Wc = points.Wm, points.Wc
        self.x = np.zeros(dim_x)
        self.P = np.eye(dim_x)
        self.Q = np.eye(dim_x)
        self.R = np.eye(dim_z)
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()
        self.sigmas_f = np.zeros((points.num_sigmas(), dim_x))
        self.y = np.zeros(dim_z)
        self.S = np.eye(dim_z)
        self.K = np.zeros((dim_x, dim_z))
        self.mahalanobis = 0.0

    def _apply(self, fn: Callable, sigmas: np.ndarray, kwargs: dict) -> np.ndarray:
        if self.vectorized:
            return np.asarray(fn(sigmas, **kwargs), float)
        return np.stack([np.asarray(fn(s, **kwargs), float) for s in sigmas])

    def predict(self, Q: np.ndarray | None = None, fx: Callable | None = None, **fx_args) -> None:
        """Prediction step (Table 6.1 steps 1-4): sigma points of N(x, P) through ``fx``,
        unscented transform, plus the additive process noise ``Q`` (default ``self.Q``)."""
        sigmas = self.points.sigma_points(self.x, self.P)                      # step 1
        self.sigmas_f = self._apply(fx or self.fx, sigmas, fx_args)            # step 2
        self.x, self.P = unscented_transform(                                  # steps 3-4
            self.sigmas_f, self.Wm, self.Wc, self.Q if Q is None else Q,
            self.x_mean_fn, self.residual_x)
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()

    def innovation(self, z: np.ndarray, R: np.ndarray | None = None, hx: Callable | None = None,
                   sigmas: np.ndarray | None = None, **hx_args):
        """Table 6.1 steps 5-10 without changing the state: ``(y, S, Pxz, K, d2)`` for
        measurement ``z`` (``d2 = y^T S^-1 y``, the squared Mahalanobis distance / NIS).

        ``sigmas`` (shape (2n + 1, dim_x)), when given, are used instead of re-drawing sigma
        points from (x, P) — e.g. ``self.sigmas_f``, the points propagated by :meth:`predict`
        (filterpy's shortcut; their weighted mean is ``x``).
        """
        z = np.asarray(z, float)
        if sigmas is None:
            sigmas = self.points.sigma_points(self.x, self.P)                  # step 5
        sigmas_h = self._apply(hx or self.hx, sigmas, hx_args)                 # step 6
        zp, S = unscented_transform(sigmas_h, self.Wm, self.Wc,                # steps 7-8
                                    self.R if R is None else R, self.z_mean_fn, self.residual_z)
        Pxz = cross_covariance(sigmas, self.x, sigmas_h, zp, self.Wc,          # step 9
                               self.residual_x, self.residual_z)
        y = self.residual_z(z, zp)
        K = np.linalg.solve(S.T, Pxz.T).T                                      # step 10: Pxz S^-1
        return y, S, Pxz, K, float(y @ np.linalg.solve(S, y))

    def update(self, z: np.ndarray, R: np.ndarray | None = None, hx: Callable | None = None,
               gate: float | None = None, sigmas: np.ndarray | None = None, **hx_args) -> bool:
        """Measurement update (Table 6.1 steps 5-12) with measurement ``z``.

        ``R`` defaults to ``self.R``; ``gate``, when given, skips the update (returns False)
        if the squared Mahalanobis distance of the innovation exceeds it.  ``sigmas``: see
        :meth:`innovation`.  Returns True when the update was applied.
        """
        y, S, _, K, d2 = self.innovation(z, R, hx, sigmas, **hx_args)
        self.y, self.S, self.K = y, S, K
        self.mahalanobis = d2
        if gate is not None and self.mahalanobis > gate:
            return False
        self.x = self.x + K @ y                                                # step 11
        P = self.P - K @ S @ K.T                                               # step 12
        self.P = 0.5 * (P + P.T)
        self.x_post, self.P_post = self.x.copy(), self.P.copy()
        return True

    def __repr__(self) -> str:
        return f"UnscentedKalmanFilter(dim_x={self.dim_x}, dim_z={self.dim_z}, points={self.points!r})"
