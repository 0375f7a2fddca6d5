"""The one result type every estimator returns (UKF, batch and fixed-lag smoother).

Evaluation, reports and writers (spec section 4) take a :class:`Trajectory` and never care
which estimator produced it.  Only numpy here.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fgloc.frames import matrix_to_euler_zyx, matrix_to_quat


@dataclass(frozen=True)
class Trajectory:
    """Estimated body poses in L, one per camera frame.

    Attributes
    ----------
    t : ndarray of shape (n,), seconds
    p_L : ndarray of shape (n, 3), body origin in L, metres
    R_L_B : ndarray of shape (n, 3, 3), FLU body orientation in L
    position_cov : ndarray of shape (n, 3, 3), marginal position covariance in L, m^2
    attitude_sigma : ndarray of shape (n, 3), 1-sigma of (roll, pitch, yaw) of R_L_B, radians
        (NaN where the estimator does not provide it)
    o_la, o_la_sigma : float, the landmark alignment angle and its 1-sigma, radians
    landmarks_in_view : ndarray of shape (n,), int, landmarks measured at each frame
    estimator : str, e.g. ``"ukf"``, ``"smoother-batch"``
    info : dict, estimator-specific figures for summary.json (counts, timings, ...)
    """

    t: np.ndarray
    p_L: np.ndarray
    R_L_B: np.ndarray
    position_cov: np.ndarray
    attitude_sigma: np.ndarray
    o_la: float
    o_la_sigma: float
    landmarks_in_view: np.ndarray
    estimator: str
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.t)
        for name, shape in (("p_L", (n, 3)), ("R_L_B", (n, 3, 3)), ("position_cov", (n, 3, 3)),
                            ("attitude_sigma", (n, 3)), ("landmarks_in_view", (n,))):
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"Trajectory.{name}: expected shape {shape}, got {np.shape(getattr(self, name))}")

    def __len__(self) -> int:
        return len(self.t)

    @property
    def position_sigma(self) -> np.ndarray:
        """(n, 3) 1-sigma per L axis, metres."""
        return np.sqrt(np.clip(np.diagonal(self.position_cov, axis1=1, axis2=2), 0.0, None))

    @property
    def rpy(self) -> np.ndarray:
        """(n, 3) roll, pitch, yaw: Z-Y-X Euler angles of R_L_B, radians (spec section 4)."""
        return np.stack(matrix_to_euler_zyx(self.R_L_B), axis=-1)

    @property
    def quaternions(self) -> np.ndarray:
        """(n, 4) R_L_B as unit quaternions, TUM order (qx, qy, qz, qw)."""
        return matrix_to_quat(self.R_L_B)

    @property
    def with_landmarks(self) -> np.ndarray:
        """(n,) bool: frames where at least one landmark was measured."""
        return np.asarray(self.landmarks_in_view) > 0
