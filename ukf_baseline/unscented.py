"""The unscented transform as free functions, with injected mean and residual functions
(thesis eq. 6.19-6.20, 6.23-6.24, 6.27-6.29).

Angles are handled by the functions passed in (filterpy's ``x_mean_fn`` / ``residual_x``
habit), never by special cases here.  :func:`angle_aware_mean` and
:func:`angle_aware_residual` build such functions for a given set of angle entries.
Only numpy (and :func:`fgloc.frames.wrap_angle`) here.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from fgloc.frames import wrap_angle

MeanFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
ResidualFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def weighted_mean(sigmas: np.ndarray, Wm: np.ndarray) -> np.ndarray:
    """Plain weighted sum ``sum_i Wm[i] sigmas[i]`` (eq. 6.19), shape (dim,)."""
    return np.asarray(Wm, float) @ np.asarray(sigmas, float)


def angle_aware_mean(angle_indices: Sequence[int]) -> MeanFn:
    """A mean function for vectors whose ``angle_indices`` entries are angles (radians).

    Non-angle entries: the weighted sum (eq. 6.19).  Angle entries: the weighted circular
    mean ``atan2(sum w sin, sum w cos)`` (the "normalisation functions" of thesis section
    6.3; Thrun leaves this to the implementer), in [-pi, pi).
    """
    idx = np.asarray(list(angle_indices), dtype=int)

    def mean_fn(sigmas: np.ndarray, Wm: np.ndarray) -> np.ndarray:
        sigmas = np.asarray(sigmas, float)
        Wm = np.asarray(Wm, float)
        x = Wm @ sigmas
        if idx.size:
            a = sigmas[:, idx]
            x[idx] = wrap_angle(np.arctan2(Wm @ np.sin(a), Wm @ np.cos(a)))
        return x

    return mean_fn


def angle_aware_residual(angle_indices: Sequence[int]) -> ResidualFn:
    """A residual function ``(a, b) -> a - b`` with the ``angle_indices`` entries wrapped to
    [-pi, pi); broadcasts over leading axes."""
    idx = np.asarray(list(angle_indices), dtype=int)

    def residual_fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = np.asarray(a, float) - np.asarray(b, float)
        if idx.size:
            d[..., idx] = wrap_angle(d[..., idx])
        return d

    return residual_fn


def _subtract(a, b):
    return np.asarray(a, float) - np.asarray(b, float)


def unscented_transform(sigmas: np.ndarray, Wm: np.ndarray, Wc: np.ndarray,
                        noise_cov: np.ndarray | None = None,
                        mean_fn: MeanFn | None = None,
                        residual_fn: ResidualFn | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of transformed sigma points (eq. 6.19-6.20; 6.23-6.24; 6.27-6.28).

    Parameters
    ----------
    sigmas : ndarray of shape (2n + 1, dim)
        Sigma points after the (non-linear) function, one per row.
    Wm, Wc : ndarray of shape (2n + 1,)
        Mean and covariance weights.
    noise_cov : ndarray of shape (dim, dim), optional
        Additive noise covariance (Qp or Rm), added to the result.
    mean_fn : callable ``(sigmas, Wm) -> mean``, optional
        Default: weighted sum.
    residual_fn : callable ``(a, b) -> a - b``, optional
        Default: plain subtraction; broadcast over rows of ``a``.

    Returns
    -------
    mean : ndarray of shape (dim,)
    cov : ndarray of shape (dim, dim), symmetric
    """
    sigmas = np.asarray(sigmas, float)
    Wc = np.asarray(Wc, float)
    mean = (mean_fn or weighted_mean)(sigmas, Wm)
    d = (residual_fn or _subtract)(sigmas, mean[None, :])
    cov = (d * Wc[:, None]).T @ d
    if noise_cov is not None:
        cov = cov + np.asarray(noise_cov, float)
    return mean, 0.5 * (cov + cov.T)


def cross_covariance(sigmas_x: np.ndarray, x: np.ndarray, sigmas_z: np.ndarray, z: np.ndarray,
                     Wc: np.ndarray, residual_x: ResidualFn | None = None,
                     residual_z: ResidualFn | None = None) -> np.ndarray:
    """State-measurement cross-covariance (eq. 6.29), shape (dim_x, dim_z)."""
    dx = (residual_x or _subtract)(np.asarray(sigmas_x, float), np.asarray(x, float)[None, :])
    dz = (residual_z or _subtract)(np.asarray(sigmas_z, float), np.asarray(z, float)[None, :])
    return (dx * np.asarray(Wc, float)[:, None]).T @ dz
