"""Trajectory alignment: Umeyama least-squares SE(3) / Sim(3), and a 4-DoF yaw variant.

A reference recorded in another frame (the thesis's DGPS in NED, a motion-capture world frame)
is compared with an estimate in L only after a rigid (or similarity) transform maps one onto
the other.  :func:`umeyama` follows Umeyama (1991), "Least-squares estimation of
transformation parameters between two point patterns", IEEE PAMI 13(4); its equation numbers
are quoted beside the lines.  It is the same estimator as ``evo.core.geometry.umeyama_alignment``
(the test suite checks the two agree on real trajectories).

Only numpy is imported here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ALIGN_MODES = ("none", "se3", "sim3", "yaw")


@dataclass(frozen=True)
class Alignment:
    """A similarity transform ``y = s * R @ x + t`` that maps estimate points onto the reference.

    Attributes
    ----------
    R : ndarray of shape (3, 3), rotation (reference frame <- estimate frame)
    t : ndarray of shape (3,), translation, metres (reference frame)
    s : float, scale (1 for SE(3) and yaw alignment)
    mode : str, one of ``ALIGN_MODES``
    """

    R: np.ndarray
    t: np.ndarray
    s: float = 1.0
    mode: str = "none"

    @classmethod
    def identity(cls) -> "Alignment":
        return cls(np.eye(3), np.zeros(3), 1.0, "none")

    def apply(self, p: np.ndarray, R: np.ndarray | None = None):
        """Map points ``p`` (n, 3) and optionally orientations ``R`` (n, 3, 3) with this transform.

        Returns ``(p', R')``: ``p' = s R p + t`` and ``R' = R_align @ R`` (``None`` if no ``R``).
        """
        p = np.asarray(p, dtype=float)
        p_out = self.s * p @ self.R.T + self.t
        R_out = None if R is None else np.einsum("ij,njk->nik", self.R, np.asarray(R, dtype=float))
        return p_out, R_out

    @property
    def yaw(self) -> float:
        """Rotation about z of ``R`` (radians); meaningful when the frames share gravity."""
        return float(np.arctan2(self.R[1, 0], self.R[0, 0]))

    def as_dict(self) -> dict:
        return {"mode": self.mode, "R": self.R.tolist(), "t": self.t.tolist(), "s": float(self.s),
                "yaw_rad": self.yaw}


def umeyama(x: np.ndarray, y: np.ndarray, with_scale: bool = False) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares ``(R, t, s)`` minimising ``sum ||y_i - (s R x_i + t)||^2``.

    Parameters
    ----------
    x : ndarray of shape (n, m), points to be mapped (the estimate)
    y : ndarray of shape (n, m), target points (the reference), same order
    with_scale : bool, estimate the scale ``s`` (Sim(m)); else ``s = 1`` (SE(m))

    Returns
    -------
    R : ndarray of shape (m, m), proper rotation (det = +1)
    t : ndarray of shape (m,)
    s : float

    Raises
    ------
    ValueError
        Shapes differ, fewer than 2 points, or the point set is degenerate (rank < m - 1),
        so the rotation is not determined.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 2:
        raise ValueError(f"umeyama: x and y must be (n, m) arrays of the same shape, got {x.shape} and {y.shape}")
    n, m = x.shape
    if n < 2:
        raise ValueError(f"umeyama: need at least 2 point pairs, got {n}")
    mean_x = x.mean(axis=0)                                  # eq. 34
    mean_y = y.mean(axis=0)                                  # eq. 35
    xc, yc = x - mean_x, y - mean_y
    sigma_x = np.sum(xc * xc) / n                            # eq. 36
    cov_xy = yc.T @ xc / n                                   # eq. 38
    U, d, Vt = np.linalg.svd(cov_xy)
    if np.count_nonzero(d > np.finfo(float).eps) < m - 1:
        raise ValueError("umeyama: degenerate point set (collinear or coincident), rotation undetermined")
    S = np.eye(m)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0.0:          # eq. 43
        S[m - 1, m - 1] = -1.0
    R = U @ S @ Vt                                           # eq. 40
    s = float(np.trace(np.diag(d) @ S) / sigma_x) if with_scale else 1.0   # eq. 42
    t = mean_y - s * R @ mean_x                              # eq. 41
    return R, t, s


def yaw_alignment(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """4-DoF least squares: rotation about z and a 3-D translation, ``y ~ Rz(a) x + t``.

    For two gravity-aligned frames that differ by a heading (e.g. L and ENU differ by O_LA):
    the planar Umeyama problem on (x, y) gives the angle, z is aligned by its mean offset.

    Parameters
    ----------
    x, y : ndarray of shape (n, 3)

    Returns
    -------
    R : ndarray of shape (3, 3), a rotation about z
    t : ndarray of shape (3,)
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"yaw_alignment: x and y must be (n, 3) arrays of one shape, got {x.shape} and {y.shape}")
    xc = x[:, :2] - x[:, :2].mean(axis=0)
    yc = y[:, :2] - y[:, :2].mean(axis=0)
    # Maximise sum y_i . Rz(a) x_i: a = atan2(sum x cross y, sum x . y).
    a = np.arctan2(np.sum(xc[:, 0] * yc[:, 1] - xc[:, 1] * yc[:, 0]), np.sum(xc * yc))
    c, s = np.cos(a), np.sin(a)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    t = y.mean(axis=0) - R @ x.mean(axis=0)
    return R, t


def align(p_ref: np.ndarray, p_est: np.ndarray, mode: str = "se3") -> Alignment:
    """The transform mapping ``p_est`` onto ``p_ref`` (both (n, 3), associated pairs).

    ``mode``: ``"none"`` (identity), ``"se3"`` (rotation + translation), ``"sim3"`` (plus
    scale), ``"yaw"`` (rotation about z + translation).
    """
    if mode not in ALIGN_MODES:
        raise ValueError(f"align: mode must be one of {ALIGN_MODES}, got {mode!r}")
    if mode == "none":
        return Alignment.identity()
    if mode == "yaw":
        R, t = yaw_alignment(p_est, p_ref)
        return Alignment(R, t, 1.0, mode)
    R, t, s = umeyama(p_est, p_ref, with_scale=(mode == "sim3"))
    return Alignment(R, t, s, mode)
