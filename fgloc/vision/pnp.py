"""Projection with distortion and PnP on a landmark's 12 inner corners (thesis section 5.3).

Small, shared helpers: the simulator projects true corners and solves PnP on noisy ones; the
detector solves PnP on found corners; the smoother may reuse both.  Conventions: OpenCV's
(pixel (0, 0) centre at 0.0; C is X right, Y down, Z along the optical axis); distortion is
OpenCV's 5-coefficient model k1, k2, p1, p2, k3.  Others may add functions at the end.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_METHODS = ("iterative", "ippe")
_LM_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-12)   # solvePnPRefineLM


def pinhole_project(p_C, K) -> np.ndarray:
    """Points (n, 3) in C -> undistorted pixels (n, 2) (no distortion).  Points must have
    ``z > 0``; this is the geometry on which visibility is decided."""
    p_C = np.asarray(p_C, float)
    K = np.asarray(K, float)
    x = p_C[:, :2] / p_C[:, 2:3]
    return x @ K[:2, :2].T + K[:2, 2]


def project_points(p_C, K, dist) -> np.ndarray:
    """Points (n, 3) in the camera frame C -> distorted pixels (n, 2), via
    ``cv2.projectPoints`` with the identity pose."""
    p_C = np.ascontiguousarray(np.asarray(p_C, float).reshape(-1, 1, 3))
    uv, _ = cv2.projectPoints(p_C, np.zeros(3), np.zeros(3), np.asarray(K, float),
                              np.asarray(dist, float).ravel())
    return uv.reshape(-1, 2)


def project_landmark(R_C_O, t_C, object_points, K, dist) -> np.ndarray:
    """Object points (n, 3) in the landmark's own axes O, posed in C by ``p_C = R_C_O p_O +
    t_C`` -> distorted pixels (n, 2)."""
    p_C = np.asarray(object_points, float) @ np.asarray(R_C_O, float).T + np.asarray(t_C, float)
    return project_points(p_C, K, dist)


@dataclass(frozen=True)
class PnPResult:
    """A landmark pose from PnP.

    R_C_O : (3, 3) the landmark's own axes O in the camera frame C.
    t_C : (3,) metres, the origin of O (corner 0) in C — the detections.csv ``x_c, y_c, z_c``.
    rms_px : root-mean-square reprojection error over the corners, pixels.
    """

    R_C_O: np.ndarray
    t_C: np.ndarray
    rms_px: float


def solve_pnp(corners_px, object_points, K, dist, method: str = "iterative") -> PnPResult | None:
    """Pose of a planar landmark from its corners.

    Parameters
    ----------
    corners_px : ndarray of shape (n, 2), pixels, distorted (as found in the image), n >= 4
    object_points : ndarray of shape (n, 3), metres, the same corners in the landmark's own
        axes (z = 0; corner 0 at the origin), in the same order
    K : ndarray of shape (3, 3); dist : ndarray of shape (5,)
    method : ``"iterative"`` — ``cv2.SOLVEPNP_IPPE`` (closed form for planar targets) refined
        by ``cv2.solvePnPRefineLM`` (Levenberg-Marquardt on the reprojection error, the
        maximum-likelihood pose under Gaussian pixel noise); ``"ippe"`` — IPPE alone.

    Returns
    -------
    PnPResult, or None when OpenCV finds no solution or the landmark lies behind the camera.
    """
    if method not in _METHODS:
        raise ValueError(f"solve_pnp: method must be one of {sorted(_METHODS)}, got {method!r}")
    img = np.ascontiguousarray(np.asarray(corners_px, float).reshape(-1, 1, 2))
    obj = np.ascontiguousarray(np.asarray(object_points, float).reshape(-1, 1, 3))
    K = np.asarray(K, float)
    dist = np.asarray(dist, float).ravel()
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return None
    if method == "iterative":
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec, criteria=_LM_CRITERIA)
    return _result(rvec, tvec, obj, img, K, dist)


def _result(rvec, tvec, obj, img, K, dist) -> PnPResult | None:
    """PnPResult of one OpenCV pose with its reprojection RMS; None behind the camera."""
    R, _ = cv2.Rodrigues(rvec)
    t = tvec.ravel()
    if t[2] <= 0 or not np.all(np.isfinite(t)):
        return None
    proj = project_landmark(R, t, obj.reshape(-1, 3), K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj - img.reshape(-1, 2)) ** 2, axis=1))))
    return PnPResult(R_C_O=R, t_C=t, rms_px=rms)


# --------------------------------------------------------------------------- added by the smoother (H4)
def solve_pnp_candidates(corners_px, object_points, K, dist) -> list[PnPResult]:
    """Both IPPE solutions of a planar landmark (``cv2.solvePnPGeneric`` with
    ``SOLVEPNP_IPPE``), each refined by Levenberg-Marquardt, best reprojection first.

    A single planar target seen nearly fronto-parallel has a two-fold ambiguity (the board
    tilted one way or the mirror way); callers choose with outside information (the smoother
    uses the autopilot's gravity direction).  Candidates behind the camera are dropped.
    """
    img = np.ascontiguousarray(np.asarray(corners_px, float).reshape(-1, 1, 2))
    obj = np.ascontiguousarray(np.asarray(object_points, float).reshape(-1, 1, 3))
    K = np.asarray(K, float)
    dist = np.asarray(dist, float).ravel()
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    except cv2.error:
        return []
    out = []
    for rvec, tvec in zip(rvecs[:n], tvecs[:n]):
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec, criteria=_LM_CRITERIA)
        res = _result(rvec, tvec, obj, img, K, dist)
        if res is not None:
            out.append(res)
    return sorted(out, key=lambda r: r.rms_px)
