"""Projection with distortion and PnP on a landmark's 12 inner corners (thesis section 5.3).

Small, shared helpers: the simulator projects true corners and solves PnP on noisy ones; the
detector solves PnP on found corners; the smoother may reuse both.  Conventions: OpenCV's
(pixel (0, 0) centre at 0.0; C is X right, Y down, Z along the optical axis).  The lens is
``dist`` with ``model`` (camera.yaml ``distortion_model``): ``plumb_bob`` goes through
OpenCV's own solvers; ``equidistant`` (fisheye) through :mod:`fgloc.camera` — IPPE on the
undistorted rays, then Levenberg-Marquardt on the distorted pixel error, the same
maximum-likelihood criterion ``cv2.solvePnPRefineLM`` minimises for plumb_bob.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from fgloc import camera as camera_model

_METHODS = ("iterative", "ippe")
_LM_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-12)   # solvePnPRefineLM


def pinhole_project(p_C, K) -> np.ndarray:
    """Points (n, 3) in C -> undistorted pixels (n, 2) (no distortion).  Points must have
    ``z > 0``; this is the geometry on which visibility is decided."""
    return camera_model.pinhole_project(p_C, K)


def project_points(p_C, K, dist, model: str = "plumb_bob") -> np.ndarray:
    """Points (n, 3) in the camera frame C -> distorted pixels (n, 2)
    (:func:`fgloc.camera.project`; equal to ``cv2.projectPoints`` for plumb_bob)."""
    return camera_model.project(p_C, camera_model.Lens(K, dist, model))


def project_landmark(R_C_O, t_C, object_points, K, dist, model: str = "plumb_bob") -> np.ndarray:
    """Object points (n, 3) in the landmark's own axes O, posed in C by ``p_C = R_C_O p_O +
    t_C`` -> distorted pixels (n, 2)."""
    p_C = np.asarray(object_points, float) @ np.asarray(R_C_O, float).T + np.asarray(t_C, float)
    return project_points(p_C, K, dist, model)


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


def solve_pnp(corners_px, object_points, K, dist, method: str = "iterative",
              model: str = "plumb_bob") -> PnPResult | None:
    """Pose of a planar landmark from its corners.

    Parameters
    ----------
    corners_px : ndarray of shape (n, 2), pixels, distorted (as found in the image), n >= 4
    object_points : ndarray of shape (n, 3), metres, the same corners in the landmark's own
        axes (z = 0; corner 0 at the origin), in the same order
    K : ndarray of shape (3, 3); dist : ndarray of the model's length (5 for plumb_bob)
    method : ``"iterative"`` — ``cv2.SOLVEPNP_IPPE`` (closed form for planar targets) refined
        by ``cv2.solvePnPRefineLM`` (Levenberg-Marquardt on the reprojection error, the
        maximum-likelihood pose under Gaussian pixel noise); ``"ippe"`` — IPPE alone.
    model : camera.yaml ``distortion_model`` of ``dist`` (``plumb_bob`` or ``equidistant``).

    Returns
    -------
    PnPResult, or None when OpenCV finds no solution or the landmark lies behind the camera.
    """
    if method not in _METHODS:
        raise ValueError(f"solve_pnp: method must be one of {sorted(_METHODS)}, got {method!r}")
    if model != "plumb_bob":
        cands = _solve_lens(corners_px, object_points, K, dist, model, method == "iterative")
        return cands[0] if cands else None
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


def _result(rvec, tvec, obj, img, K, dist, model: str = "plumb_bob") -> PnPResult | None:
    """PnPResult of one OpenCV pose with its reprojection RMS; None behind the camera."""
    R, _ = cv2.Rodrigues(np.asarray(rvec, float))
    t = np.asarray(tvec, float).ravel()
    if t[2] <= 0 or not np.all(np.isfinite(t)):
        return None
    proj = project_landmark(R, t, obj.reshape(-1, 3), K, dist, model)
    rms = float(np.sqrt(np.mean(np.sum((proj - img.reshape(-1, 2)) ** 2, axis=1))))
    return PnPResult(R_C_O=R, t_C=t, rms_px=rms)


def solve_pnp_candidates(corners_px, object_points, K, dist, model: str = "plumb_bob") -> list[PnPResult]:
    """Both IPPE solutions of a planar landmark (``cv2.solvePnPGeneric`` with
    ``SOLVEPNP_IPPE``), each refined by Levenberg-Marquardt, best reprojection first.

    A single planar target seen nearly fronto-parallel has a two-fold ambiguity (the board
    tilted one way or the mirror way); callers choose with outside information (the smoother
    uses the autopilot's gravity direction).  Candidates behind the camera are dropped.
    """
    if model != "plumb_bob":
        return _solve_lens(corners_px, object_points, K, dist, model, True)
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


# --------------------------------------------------------------------------- other lens models
def _solve_lens(corners_px, object_points, K, dist, model: str, refine: bool) -> list[PnPResult]:
    """Both IPPE poses of a planar target for a lens OpenCV's PnP does not model: IPPE on the
    undistorted rays (identity K, no distortion), each refined (when ``refine``) by
    :func:`refine_pose` on the distorted pixel error; best reprojection first."""
    lens = camera_model.Lens(K, dist, model)
    img = np.asarray(corners_px, float).reshape(-1, 2)
    obj = np.ascontiguousarray(np.asarray(object_points, float).reshape(-1, 1, 3))
    rays = camera_model.undistort_points(img, lens)
    if not np.all(np.isfinite(rays)):
        return []
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, np.ascontiguousarray(rays.reshape(-1, 1, 2)),
                                                 np.eye(3), np.zeros(5), flags=cv2.SOLVEPNP_IPPE)
    except cv2.error:
        return []
    out = []
    for rvec, tvec in zip(rvecs[:n], tvecs[:n]):
        R, _ = cv2.Rodrigues(rvec)
        t = tvec.ravel()
        if refine:
            R, t = refine_pose(R, t, img, obj.reshape(-1, 3), lens)
        res = _result(cv2.Rodrigues(R)[0], t, obj, img, K, dist, model)
        if res is not None:
            out.append(res)
    return sorted(out, key=lambda r: r.rms_px)


def refine_pose(R_C_O, t_C, corners_px, object_points, camera, iterations: int = 50):
    """Levenberg-Marquardt on the pixel reprojection error of ``p_C = R_C_O p_O + t_C`` with
    the camera's own lens (:func:`fgloc.camera.project` and its analytic Jacobian); the pose
    is perturbed as ``R <- exp([w]x) R``, ``t <- t + dt``.  Returns ``(R_C_O, t_C)``."""
    R = np.asarray(R_C_O, float).copy()
    t = np.asarray(t_C, float).copy()
    obj = np.asarray(object_points, float).reshape(-1, 3)
    img = np.asarray(corners_px, float).reshape(-1, 2)

    def cost(R, t):
        p_C = obj @ R.T + t
        if np.any(p_C[:, 2] <= 0):
            return np.inf, None, p_C
        r = (camera_model.project(p_C, camera) - img).ravel()
        return float(r @ r), r, p_C

    c, r, p_C = cost(R, t)
    lam = 1e-3
    for _ in range(iterations):
        if r is None:
            break
        Jp = camera_model.project_jacobian(p_C, camera)            # (n, 2, 3) d uv / d p_C
        q = p_C - t                                                 # R p_O
        skew = np.zeros((len(q), 3, 3))                             # d (R p_O) / d w = -[R p_O]x
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = q[:, 2], -q[:, 1], q[:, 0]
        skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = -q[:, 2], q[:, 1], -q[:, 0]
        J = np.concatenate([Jp @ skew, Jp], axis=2).reshape(-1, 6)
        H, g = J.T @ J, J.T @ r
        improved = False
        for _ in range(10):
            step = -np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), g)
            R_new = cv2.Rodrigues(step[:3])[0] @ R
            t_new = t + step[3:]
            c_new, r_new, p_new = cost(R_new, t_new)
            if c_new < c:
                improved = True
                R, t, c, r, p_C = R_new, t_new, c_new, r_new, p_new
                lam = max(lam / 10.0, 1e-12)
                break
            lam *= 10.0
        if not improved or np.max(np.abs(step)) < 1e-12:
            break
    return R, t
