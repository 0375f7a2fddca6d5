"""Monte Carlo of the PnP measurement noise (thesis sections 4.3.1, 5.4).

The thesis measured the spread of solvePnP's corner-0 vector with a stationary camera at
several distances from one landmark, converted it to range / azimuth / elevation and fitted
``sigma_R^2 = C R^4`` (eq. 4.33, 5.2: C = 1.5e-8, averaged over the distances) with constant
angle variances (eq. 4.34, values not stated).  :func:`pnp_noise_study` repeats that
experiment through the simulator's own measurement chain (project with distortion, pixel
noise, :func:`fgloc.vision.pnp.solve_pnp`), and :func:`pixel_sigma_for_range_c` inverts it:
for small noise the PnP error is linear in the pixel noise, so ``C`` scales with
``pixel_sigma^2``.  Only numpy (and the PnP helper) here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.frames import camera_to_body, rot_x, rot_y
from fgloc.models import cartesian_to_rae, rae_residual
from fgloc.vision.pnp import project_landmark, solve_pnp


@dataclass(frozen=True)
class NoiseRow:
    """One distance of the study: mean range (m), sample sigmas of range (m), azimuth and
    elevation (rad) of the corner-0 vector in the body frame, and ``C = var(R) / R^4``."""

    distance: float
    range_mean: float
    sigma_range: float
    sigma_azimuth: float
    sigma_elevation: float
    C: float
    n: int


def landmark_pose_below(distance: float, board_centre_own, tilt=(0.0, 0.0)):
    """The landmark's own axes in C for a camera ``distance`` metres above the board, looking
    straight down at the board's centre (optionally tilted by ``tilt`` = (about X_C, about Y_C)
    radians).  Returns (R_C_O (3, 3), t_C (3,)), t_C = corner 0 in C.

    Landmark x (right on the sheet) maps to the image's +X_C and landmark y (up the sheet)
    to -Y_C, z (out of the face, towards the camera) to -Z_C.
    """
    R_C_O = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    R_tilt = rot_x(tilt[0]) @ rot_y(tilt[1])
    R_C_O = R_tilt @ R_C_O
    centre_C = R_tilt @ np.array([0.0, 0.0, distance])
    t_C = centre_C - R_C_O @ np.asarray(board_centre_own, float)
    return R_C_O, t_C


def pnp_noise_study(camera, object_points, distances, pixel_sigma: float, n: int = 1000, rng=None,
                    tilt=(0.0, 0.0), method: str = "iterative") -> list[NoiseRow]:
    """Sample sigmas of the PnP corner-0 vector as RAE (body frame) at each distance.

    Parameters
    ----------
    camera : fgloc.flight.Camera (K, dist, R_body_camera, t_body_camera used)
    object_points : ndarray of shape (12, 3), the board's inner corners in its own axes, metres
    distances : sequence of floats, camera height above the board centre, metres
    pixel_sigma : 1-sigma Gaussian noise per pixel coordinate
    n : Monte Carlo samples per distance
    """
    rng = np.random.default_rng(rng)
    obj = np.asarray(object_points, float)
    centre = 0.5 * (obj.min(axis=0) + obj.max(axis=0))
    rows = []
    for d in distances:
        R_C_O, t_C = landmark_pose_below(float(d), centre, tilt)
        uv_true = project_landmark(R_C_O, t_C, obj, camera.K, camera.dist, camera.distortion_model)
        rae_true = cartesian_to_rae(camera_to_body(t_C, camera.R_body_camera, camera.t_body_camera))
        rae = []
        for _ in range(n):
            res = solve_pnp(uv_true + rng.normal(0.0, pixel_sigma, uv_true.shape), obj, camera.K, camera.dist, method,
                            camera.distortion_model)
            if res is not None:
                rae.append(cartesian_to_rae(camera_to_body(res.t_C, camera.R_body_camera, camera.t_body_camera)))
        rae = np.asarray(rae)
        dev = rae_residual(rae, rae_true)
        dev -= dev.mean(axis=0)
        sig = np.sqrt(np.sum(dev**2, axis=0) / (len(rae) - 1))      # eq. 4.16
        r_mean = float(rae[:, 0].mean())
        rows.append(NoiseRow(distance=float(d), range_mean=r_mean, sigma_range=float(sig[0]),
                             sigma_azimuth=float(sig[1]), sigma_elevation=float(sig[2]),
                             C=float(sig[0] ** 2 / r_mean**4), n=len(rae)))   # eq. 5.2 solved for C
    return rows


def pixel_sigma_for_range_c(rows: list[NoiseRow], pixel_sigma: float, target_c: float = 1.5e-8) -> float:
    """The pixel sigma that makes the distance-averaged C (thesis section 5.4: "the average of
    C at all sample distances") equal ``target_c``, from a study run at ``pixel_sigma``
    (C is proportional to pixel_sigma^2 in the small-noise regime)."""
    c_mean = float(np.mean([r.C for r in rows]))
    return float(pixel_sigma * np.sqrt(target_c / c_mean))
