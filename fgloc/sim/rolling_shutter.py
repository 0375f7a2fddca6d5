"""Rolling shutter: where a moving camera really images a point (spec section 1).

A frame stamped ``t`` exposes image row ``v`` at ``t + readout_time * v / image_height``, so a
point is imaged at the camera pose of the row it lands on — which depends on that pose.  The
fixed point ``v = row(project(X, pose(t + readout_time * v / H)))`` is found by iterating:
project at the frame time, take the row, re-pose, re-project.  The map contracts by the image
speed times ``readout_time / H`` (about 0.01-0.03 per step at the thesis's speeds), so a few
iterations reach 1e-9 px.  Only numpy (and the projection helper).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from fgloc import camera as camera_model

#: Stop when no corner moved more than this between iterations (pixels).
TOLERANCE_PX = 1e-9
MAX_ITERATIONS = 30


def points_in_camera_at(points_L, R_L_B, p_L, R_body_camera, t_body_camera) -> np.ndarray:
    """Points (n, 3) in L -> C, each with its own body pose ``R_L_B`` (n, 3, 3), ``p_L`` (n, 3)."""
    d = np.asarray(points_L, float) - np.asarray(p_L, float)
    v_B = np.einsum("nji,nj->ni", np.asarray(R_L_B, float), d)                        # R_L_B^T d
    return (v_B - np.asarray(t_body_camera, float)) @ np.asarray(R_body_camera, float)   # R_bc^T (v_B - t)


def rolling_shutter_project(points_L, pose_at: Callable, t_frame: float, camera, readout_time: float,
                            tolerance_px: float = TOLERANCE_PX, max_iterations: int = MAX_ITERATIONS):
    """Pixels of points seen by a rolling-shutter camera, each at its own row's time.

    Parameters
    ----------
    points_L : ndarray (n, 3), metres in L.
    pose_at : callable t (n,) -> (R_L_B (n, 3, 3), p_L (n, 3)), the true body pose at times
        on the clock of ``t_frame``.
    t_frame : float, the time row 0 is exposed.
    camera : fgloc.flight.Camera (K, dist, image_size, R_body_camera, t_body_camera).
    readout_time : float, s from row 0 to the last row (0: global shutter).

    Returns
    -------
    uv : ndarray (n, 2), distorted pixels; dt : ndarray (n,), each point's row time minus
    ``t_frame`` (s), ``readout_time * uv[:, 1] / H``; p_C : ndarray (n, 3), the points in C
    at their row's pose.
    """
    X = np.asarray(points_L, float).reshape(-1, 3)
    n = len(X)
    H = float(camera.image_size[1])

    def at(dt):
        R, p = pose_at(t_frame + dt)
        p_C = points_in_camera_at(X, R, p, camera.R_body_camera, camera.t_body_camera)
        return camera_model.project(p_C, camera), p_C

    dt = np.zeros(n)
    uv, p_C = at(dt)
    if readout_time == 0:
        return uv, dt, p_C
    for _ in range(max_iterations):
        dt = readout_time * uv[:, 1] / H
        uv_new, p_C = at(dt)
        moved = float(np.max(np.abs(uv_new - uv))) if n else 0.0
        uv = uv_new
        if moved < tolerance_px:
            break
    return uv, readout_time * uv[:, 1] / H, p_C
