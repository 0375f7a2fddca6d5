"""Scaled sigma points and their weights (thesis section 6.2, eq. 6.13-6.18 and 6.37).

The thesis follows Thrun, *Probabilistic Robotics*, Table 3.4: ``2n + 1`` points, scaling
parameters ``alpha, beta, kappa``, ``lambda = alpha^2 (n + kappa) - n`` (eq. 6.37) and spread
``gamma = sqrt(n + lambda)``.  With the thesis's alpha = 1.08, kappa = 0 and n = 7,
lambda = 1.1648 (the thesis prints 1.168, section 6.3 — a rounding slip; eq. 6.37 is used).
Only numpy here.
"""
from __future__ import annotations

from typing import Callable

import numpy as np


def scaling_lambda(n: int, alpha: float, kappa: float) -> float:
    """``lambda = alpha^2 (n + kappa) - n`` (eq. 6.37; 1.1648 for the thesis's filter)."""
    return alpha**2 * (n + kappa) - n                      # eq. 6.37


def scaled_weights(n: int, alpha: float, beta: float, kappa: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance weights of the ``2n + 1`` scaled sigma points.

    Parameters
    ----------
    n : int
        State dimension.
    alpha, beta, kappa : float
        Scaling parameters (thesis: 1.08, 2, 0).

    Returns
    -------
    Wm, Wc : ndarray of shape (2n + 1,)
        ``Wm[0] = lambda / (n + lambda)`` (eq. 6.17),
        ``Wc[0] = Wm[0] + (1 - alpha^2 + beta)`` (eq. 6.18; the thesis's extracted text drops
        the square on alpha, Thrun eq. 3.67 has it), ``Wm[i] = Wc[i] = 1 / (2 (n + lambda))``.
    """
    if n < 1:
        raise ValueError(f"n: expected a positive state dimension, got {n}")
    if alpha <= 0:
        raise ValueError(f"alpha: expected > 0, got {alpha}")
    lam = scaling_lambda(n, alpha, kappa)
    if n + lam <= 0:
        raise ValueError(f"n + lambda must be positive (alpha={alpha}, kappa={kappa}, n={n})")
    Wm = np.full(2 * n + 1, 0.5 / (n + lam))
    Wc = Wm.copy()
    Wm[0] = lam / (n + lam)                                # eq. 6.17
    Wc[0] = lam / (n + lam) + (1.0 - alpha**2 + beta)      # eq. 6.18
    return Wm, Wc


def cholesky_sqrt(P: np.ndarray) -> np.ndarray:
    """Lower-triangular ``M`` with ``M M^T = P`` (eq. 6.16); raises ``np.linalg.LinAlgError``
    when ``P`` is not positive definite."""
    return np.linalg.cholesky(P)


class ScaledSigmaPoints:
    """The thesis's scaled sigma points (eq. 6.13-6.18), filterpy's ``MerweScaledSigmaPoints``
    in spirit.

    Parameters
    ----------
    n : int
        State dimension (7 for the thesis filter: 15 points).
    alpha, beta, kappa : float
        Scaling parameters.
    sqrt_method : callable, optional
        ``P -> M`` with ``M M^T = P``; columns of ``M`` give the spread directions.
        Default: lower Cholesky factor.

    Attributes
    ----------
    Wm, Wc : ndarray of shape (2n + 1,)
    lambda_, gamma : float
        ``lambda`` of eq. 6.37 and the spread ``gamma = sqrt(n + lambda)``.
    """

    def __init__(self, n: int, alpha: float, beta: float, kappa: float,
                 sqrt_method: Callable[[np.ndarray], np.ndarray] | None = None):
        self.n = int(n)
        self.alpha, self.beta, self.kappa = float(alpha), float(beta), float(kappa)
        self.Wm, self.Wc = scaled_weights(self.n, self.alpha, self.beta, self.kappa)
        self.lambda_ = scaling_lambda(self.n, self.alpha, self.kappa)
        self.gamma = float(np.sqrt(self.n + self.lambda_))
        self.sqrt = cholesky_sqrt if sqrt_method is None else sqrt_method

    def num_sigmas(self) -> int:
        return 2 * self.n + 1

    def sigma_points(self, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Sigma points of N(x, P), shape (2n + 1, n), one per row (eq. 6.13-6.15).

        Row 0 is ``x``; rows ``1..n`` are ``x + gamma M[:, i]`` and rows ``n+1..2n`` are
        ``x - gamma M[:, i]`` with ``M = sqrt(P)``.  Angle entries are not wrapped: the
        models take any real angle, and the mean/residual functions wrap.
        """
        x = np.asarray(x, dtype=float)
        P = np.asarray(P, dtype=float)
        if x.shape != (self.n,) or P.shape != (self.n, self.n):
            raise ValueError(f"x, P: expected shapes ({self.n},), ({self.n}, {self.n}); got {x.shape}, {P.shape}")
        M = self.gamma * self.sqrt(P)
        sigmas = np.empty((2 * self.n + 1, self.n))
        sigmas[0] = x                                       # eq. 6.13
        sigmas[1:self.n + 1] = x + M.T                      # eq. 6.14
        sigmas[self.n + 1:] = x - M.T                       # eq. 6.15
        return sigmas

    def __repr__(self) -> str:
        return (f"ScaledSigmaPoints(n={self.n}, alpha={self.alpha}, beta={self.beta}, "
                f"kappa={self.kappa}, lambda={self.lambda_:.4f})")
