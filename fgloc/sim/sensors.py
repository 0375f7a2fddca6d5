"""Simulated sensors: the camera's landmark measurements and the autopilot's telemetry.

Landmarks are measured the way the real pipeline measures them (thesis section 5.3): the 12
inner corners are projected through the camera (with its distortion), pixel noise is added
and ``cv2.solvePnP`` turns them into corner 0 in the camera frame.  A landmark is measured
only when its whole A3 sheet is in view — decided on the undistorted pinhole geometry, since
a distortion polynomial folds far off-axis points back into the image.  Telemetry is the true
NED velocity and autopilot attitude with white Gaussian noise (thesis section 4.2.1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc import camera as camera_model
from fgloc.flightdata import Camera, LandmarkMap, Telemetry
from fgloc.frames import autopilot_from_R_L_B, body_to_camera, l_to_ned, wrap_angle
from fgloc.sim.layouts import sheet_outline_L, sheet_outlines_L
from fgloc.vision.pnp import pinhole_project, solve_pnp


def points_in_camera(points_L, R_L_B, p_L, camera: Camera) -> np.ndarray:
    """Points (n, 3) in L -> camera frame C for a body pose (R_L_B (3, 3), p_L (3,))."""
    v_B = (np.asarray(points_L, float) - np.asarray(p_L, float)) @ np.asarray(R_L_B, float)
    return body_to_camera(v_B, camera.R_body_camera, camera.t_body_camera)


def in_image(uv, image_size, border_px: float = 0.0) -> np.ndarray:
    """(n,) bool: pixel positions inside the image, ``border_px`` from its edges.  The image
    covers [-0.5, w - 0.5] x [-0.5, h - 0.5] (OpenCV: pixel centres at integers)."""
    w, h = image_size
    uv = np.asarray(uv, float)
    return ((uv[:, 0] >= -0.5 + border_px) & (uv[:, 0] <= w - 0.5 - border_px)
            & (uv[:, 1] >= -0.5 + border_px) & (uv[:, 1] <= h - 0.5 - border_px))


def sheet_visible(camera: Camera, landmarks: LandmarkMap, landmark_id: int, R_L_B, p_L,
                  min_depth: float = 0.1, border_px: float = 0.0) -> bool:
    """True when the landmark's whole sheet is in view (thesis section 5.2: "a landmark will
    only be recognised if the entire landmark falls within the FOV"): its four corners lie at least
    ``min_depth`` in front of the camera and project (undistorted pinhole) inside the image.
    The sheet and the image are convex, so four corners inside means the whole sheet inside.
    Also requires the 12 inner corners, distorted, to land in the image (they always do for a
    monotonic barrel distortion; a strong pincushion could push them out).

    One landmark, one pose: the reference form of the rule; :func:`visible_sets` applies the
    same rule to many poses and landmarks at once."""
    sheet_C = points_in_camera(sheet_outline_L(landmarks, landmark_id), R_L_B, p_L, camera)
    if np.any(sheet_C[:, 2] < min_depth):
        return False
    if not np.all(in_image(_outline_px(pinhole_project(sheet_C, camera.K), camera), camera.image_size, border_px)):
        return False
    return inner_corners_in_image(camera, landmarks.corners_L(landmark_id), R_L_B, p_L)


def inner_corners_in_image(camera: Camera, corners_L, R_L_B, p_L) -> bool:
    """True when a board's inner corners (n, 3) in L, projected with the camera's distortion,
    all land in the image (the last test of :func:`sheet_visible`)."""
    corners_C = points_in_camera(corners_L, R_L_B, p_L, camera)
    return bool(np.all(in_image(camera_model.project(corners_C, camera), camera.image_size)))


def _outline_px(uv_pinhole, camera: Camera) -> np.ndarray:
    """Sheet corners (..., 2) in pinhole pixels -> the pixels the visibility rule tests: the
    pinhole ones for plumb_bob (a polynomial folds far off-axis points back into the image),
    the distorted ones for the equidistant lens (monotonic up to 90 degrees off axis)."""
    if camera.distortion_model == "plumb_bob":
        return uv_pinhole
    shape = np.shape(uv_pinhole)
    with np.errstate(invalid="ignore"):
        return camera_model.distort_pixels(np.reshape(uv_pinhole, (-1, 2)), camera).reshape(shape)


def sheets_in_pinhole_view(camera: Camera, sheets_L, R_L_B, p_L, min_depth: float = 0.1,
                           border_px: float = 0.0) -> np.ndarray:
    """(n, m) bool: the first two tests of :func:`sheet_visible` (the four sheet corners at
    least ``min_depth`` in front of the camera and inside the image, undistorted pinhole) for
    every pose and sheet at once.

    Parameters
    ----------
    sheets_L : (m, 4, 3) sheet corners in L (:func:`sheet_outlines_L`), metres
    R_L_B : (n, 3, 3); p_L : (n, 3) body poses in L, metres
    """
    sheets = np.asarray(sheets_L, float)
    p_L = np.asarray(p_L, float)
    R_bc = np.asarray(camera.R_body_camera, float)
    t_bc = np.asarray(camera.t_body_camera, float)
    K = np.asarray(camera.K, float)
    d = sheets[None, :, :, :] - p_L[:, None, None, :]                                          # (n, m, 4, 3)
    v_B = np.einsum("nmci,nij->nmcj", d, np.asarray(R_L_B, float))                             # R_L_B^T d
    v_C = np.einsum("nmcj,jk->nmck", v_B - t_bc, R_bc)                                         # R_bc^T (v_B - t)
    z = v_C[..., 2]
    ok = np.all(z >= min_depth, axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = _outline_px(v_C[..., :2] / z[..., None] @ K[:2, :2].T + K[:2, 2], camera)
    inside = in_image(np.nan_to_num(uv.reshape(-1, 2), nan=-1e9), camera.image_size, border_px).reshape(z.shape)
    return ok & np.all(inside, axis=2)


def visible_sets(camera: Camera, landmarks: LandmarkMap, R_L_B, p_L, min_depth: float = 0.1,
                 border_px: float = 0.0) -> list[np.ndarray]:
    """For each of n poses (R_L_B (n, 3, 3), p_L (n, 3)) the ids (k,) of every landmark whose
    whole sheet is in view (the rule of :func:`sheet_visible`), ascending.  The pinhole tests
    run vectorised over poses and sheets; the distorted inner corners only for the sheets
    that pass them."""
    R_L_B = np.asarray(R_L_B, float).reshape(-1, 3, 3)
    p_L = np.asarray(p_L, float).reshape(-1, 3)
    ids = np.array([lm.id for lm in landmarks.landmarks], int)
    if not len(ids):
        return [np.zeros(0, int) for _ in range(len(p_L))]
    cand = sheets_in_pinhole_view(camera, sheet_outlines_L(landmarks), R_L_B, p_L, min_depth, border_px)
    corners = {}
    out = []
    for k in range(len(p_L)):
        seen = []
        for j in np.flatnonzero(cand[k]):
            if j not in corners:
                corners[j] = landmarks.corners_L(int(ids[j]))
            if inner_corners_in_image(camera, corners[j], R_L_B[k], p_L[k]):
                seen.append(int(ids[j]))
        out.append(np.asarray(sorted(seen), int))
    return out


def visible_landmarks(camera, landmarks, R_L_B, p_L, min_depth=0.1, border_px=0.0) -> np.ndarray:
    """Ids (k,) of every landmark whose whole sheet is in view from one pose, ascending."""
    return visible_sets(camera, landmarks, R_L_B, p_L, min_depth, border_px)[0]


@dataclass(frozen=True)
class LandmarkMeasurement:
    """One simulated detection: ``p_C`` (3,) corner 0 in C from PnP, metres; ``corners_px``
    (12, 2) the noisy corners PnP used; ``corners_px_true`` (12, 2) noise-free projections;
    ``p_C_true`` (3,) the true corner 0 in C."""

    landmark_id: int
    p_C: np.ndarray
    corners_px: np.ndarray
    corners_px_true: np.ndarray
    p_C_true: np.ndarray


def measure_landmark(camera: Camera, landmarks_true: LandmarkMap, landmark_id: int, R_L_B, p_L,
                     pixel_sigma: float, rng=None, method: str = "iterative", camera_true: Camera | None = None,
                     pose_at=None, t_frame: float = 0.0) -> LandmarkMeasurement | None:
    """Project the true corners (with distortion), add N(0, pixel_sigma^2) to every pixel
    coordinate and solve PnP against the board's own geometry.  None when PnP fails.

    ``camera`` is what camera.yaml declares (PnP uses its K and dist, as the real pipeline
    does); ``camera_true`` (default: the same) is the true lens and mounting the corners are
    projected through.  With ``camera_true.readout_time > 0`` and ``pose_at`` (t (n,) ->
    (R_L_B (n, 3, 3), p_L (n, 3))), each corner is imaged at the pose of its own row's time
    after ``t_frame`` (:func:`fgloc.sim.rolling_shutter.rolling_shutter_project`); a board
    whose shifted corners leave the image is not measured (None, after the noise draw).
    """
    rng = np.random.default_rng(rng)
    cam = camera if camera_true is None else camera_true
    corners_L = landmarks_true.corners_L(landmark_id)
    corners_C = points_in_camera(corners_L, R_L_B, p_L, cam)
    rolling = pose_at is not None and cam.readout_time > 0
    if rolling:
        from fgloc.sim.rolling_shutter import rolling_shutter_project
        uv_true, _, _ = rolling_shutter_project(corners_L, pose_at, t_frame, cam, cam.readout_time)
    else:
        uv_true = camera_model.project(corners_C, cam)
    uv = uv_true + rng.normal(0.0, pixel_sigma, uv_true.shape) if pixel_sigma > 0 else uv_true.copy()
    if rolling and not np.all(in_image(uv_true, cam.image_size)):
        return None
    res = solve_pnp(uv, landmarks_true.corners_own(), camera.K, camera.dist, method, camera.distortion_model)
    if res is None:
        return None
    return LandmarkMeasurement(landmark_id=int(landmark_id), p_C=res.t_C, corners_px=uv,
                               corners_px_true=uv_true, p_C_true=corners_C[0])


def telemetry_times(t_first: float, t_last: float, rate: float, start_offset: float) -> np.ndarray:
    """Telemetry sample times (telemetry clock): from ``t_first - start_offset`` every
    ``1/rate`` seconds until past ``t_last`` (so every frame lies inside the span)."""
    t0 = t_first - start_offset
    n = int(np.floor((t_last - t0) * rate + 1e-9)) + 2
    return np.round(t0 + np.arange(n) / rate, 9)


def simulate_telemetry(t, v_L, R_L_B, o_la: float, cfg, rng=None) -> Telemetry:
    """Autopilot telemetry at times ``t`` (n,) from the true L velocity (n, 3) and R_L_B
    (n, 3, 3): NED velocity plus N(0, velocity_sigma^2) per axis, FRD-in-NED roll, pitch,
    yaw plus N(0, attitude_sigma^2) (yaw wrapped).  ``cfg`` is a TelemetryConfig."""
    rng = np.random.default_rng(rng)
    v_ned = l_to_ned(v_L, o_la)                        # inverse of eq. 4.13's NED -> L (spec section 1)
    # The autopilot's FRD-in-NED angles of the true R_L_B, via the spec's full rotation chain
    # (eq. 4.14's psi = u_psi - O_LA is its level-flight special case).
    roll, pitch, yaw = autopilot_from_R_L_B(R_L_B, o_la)
    rpy = np.stack([roll, pitch, yaw], axis=-1)
    v_ned = v_ned + rng.normal(0.0, 1.0, v_ned.shape) * np.asarray(cfg.velocity_sigma, float)   # q_v, eq. 4.13
    rpy = rpy + rng.normal(0.0, 1.0, rpy.shape) * np.asarray(cfg.attitude_sigma, float)        # q_phi,theta,psi, eq. 4.14
    rpy[:, 0] = wrap_angle(rpy[:, 0])
    rpy[:, 2] = wrap_angle(rpy[:, 2])
    return Telemetry(t=np.asarray(t, float), v_ned=v_ned, rpy=rpy, source="simulated telemetry")


def body_rates(path, t, h: float = 1e-4) -> np.ndarray:
    """(n, 3) true body angular rates about the FLU body axes (rad/s) of ``path`` at times
    ``t`` (n,): ``omega_B = Log(R_L_B(t - h)^T R_L_B(t + h)) / 2h`` (central difference of the
    attitude, error O(h^2 |omega|^3), far below any gyro's noise)."""
    from fgloc.sim.world import so3_log

    t = np.asarray(t, float)
    R0, R1 = path.state(t - h).R_L_B, path.state(t + h).R_L_B
    dR = np.einsum("nji,njk->nik", R0, R1)
    return np.stack([so3_log(m) for m in dR]) / (2.0 * h)
