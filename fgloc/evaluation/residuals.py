"""Per-landmark measurement residuals of an estimated trajectory: find a misplaced landmark.

For every detection (corner 0 of landmark j in the camera frame, from PnP) at a frame the
trajectory estimates, the landmark's *measured* position in L is
``q = p_L + R_L_B v_B`` with ``v_B = R_body_camera p_C + t_body_camera`` (spec section 1),
and its offset from the map is ``d = q - p_landmark_L``.  The RAE residual is the measured
``[range, azimuth, elevation]`` minus the one predicted by the thesis's model
(eq. 4.22-4.27).  A landmark placed elsewhere than landmarks.yaml says shows offsets that
are consistently larger than the others': its RMS offset, in units of the robust spread of
all offsets (1.4826 x the median absolute deviation per axis), exceeds ``flag_sigma``.

Only numpy here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.frames import camera_to_body
from fgloc.models import cartesian_to_rae, landmark_in_body, rae_residual


@dataclass(frozen=True)
class LandmarkResiduals:
    """Residuals per detection and their statistics per landmark.

    Per detection (m rows used): ``row`` (index into detections), ``landmark_id``, ``t``,
    ``offset_L`` (m, 3) metres, ``rae`` (m, 3) residual [m, rad, rad].
    Per landmark (ids in ``ids``): ``count``, ``mean_offset_L`` (k, 3) metres,
    ``rms_offset`` (k,) metres, ``rms_normalised`` (k,), ``flagged`` ids, ``scale_L`` (3,)
    the robust 1-sigma spread used for normalising, metres.
    """

    row: np.ndarray
    landmark_id: np.ndarray
    t: np.ndarray
    offset_L: np.ndarray
    rae: np.ndarray
    ids: np.ndarray
    count: np.ndarray
    mean_offset_L: np.ndarray
    rms_offset: np.ndarray
    rms_normalised: np.ndarray
    flagged: tuple[int, ...]
    scale_L: np.ndarray
    flag_sigma: float

    def as_rows(self) -> list[dict]:
        """Per-landmark statistics as plain dicts (for JSON / HTML tables)."""
        return [{"landmark_id": int(i), "detections": int(c),
                 "mean_offset_x_cm": 100 * float(m[0]), "mean_offset_y_cm": 100 * float(m[1]),
                 "mean_offset_z_cm": 100 * float(m[2]), "rms_offset_cm": 100 * float(r),
                 "rms_normalised": float(z), "flagged": bool(int(i) in self.flagged)}
                for i, c, m, r, z in zip(self.ids, self.count, self.mean_offset_L, self.rms_offset,
                                         self.rms_normalised)]


def landmark_residuals(trajectory, detections, camera, landmarks, flag_sigma: float = 3.0,
                       min_scale: float = 1e-3, time_tol: float = 1e-6) -> LandmarkResiduals:
    """Residuals of ``detections`` against ``trajectory`` (see the module docstring).

    Parameters
    ----------
    trajectory : Trajectory (frame times ``t`` on the camera clock, like detections.csv)
    detections : fgloc.flight.Detections
    camera : fgloc.flight.Camera (mounting)
    landmarks : fgloc.flight.LandmarkMap (the map the estimator used)
    flag_sigma : a landmark is flagged when its RMS normalised offset exceeds this
    min_scale : metres, floor of the robust spread (noise-free data would divide by zero)
    time_tol : seconds, how close a detection's time must be to a trajectory time

    Returns
    -------
    LandmarkResiduals (empty arrays when no detection matches a trajectory frame or is of a
    mapped landmark)
    """
    by_id = landmarks.by_id()
    t_traj = np.asarray(trajectory.t, float)
    if detections is None or len(detections.frame) == 0 or len(t_traj) == 0:
        rows = np.zeros(0, int)
    else:
        t_det = np.asarray(detections.t, float)
        k = np.clip(np.searchsorted(t_traj, t_det), 0, len(t_traj) - 1)
        k_lo = np.clip(k - 1, 0, len(t_traj) - 1)
        k = np.where(np.abs(t_traj[k_lo] - t_det) < np.abs(t_traj[k] - t_det), k_lo, k)
        ok = (np.abs(t_traj[k] - t_det) <= time_tol) & np.isin(np.asarray(detections.landmark_id, int), list(by_id))
        rows = np.flatnonzero(ok)
        k = k[rows]
    ids_det = np.asarray(detections.landmark_id, int)[rows] if len(rows) else np.zeros(0, int)
    if len(rows) == 0:
        z3 = np.zeros((0, 3))
        return LandmarkResiduals(rows, ids_det, np.zeros(0), z3, z3, np.zeros(0, int), np.zeros(0, int), z3,
                                 np.zeros(0), np.zeros(0), (), np.full(3, np.nan), flag_sigma)
    p_lm = np.stack([np.asarray(by_id[int(i)].position, float) for i in ids_det])
    v_B = camera_to_body(np.asarray(detections.p_C, float)[rows], camera.R_body_camera, camera.t_body_camera)
    p_L = np.asarray(trajectory.p_L, float)[k]
    R = np.asarray(trajectory.R_L_B, float)[k]
    offset = p_L + np.einsum("nij,nj->ni", R, v_B) - p_lm
    rae = rae_residual(cartesian_to_rae(v_B), cartesian_to_rae(landmark_in_body(p_L, R, p_lm)))
    med = np.median(offset, axis=0)
    scale = np.maximum(1.4826 * np.median(np.abs(offset - med), axis=0), min_scale)
    ids = np.unique(ids_det)
    count = np.array([np.sum(ids_det == i) for i in ids])
    mean_off = np.stack([offset[ids_det == i].mean(axis=0) for i in ids])
    rms_off = np.array([np.sqrt(np.mean(np.sum(offset[ids_det == i] ** 2, axis=1))) for i in ids])
    rms_norm = np.array([np.sqrt(np.mean(((offset[ids_det == i] - med) / scale) ** 2)) for i in ids])
    flagged = tuple(int(i) for i, z in zip(ids, rms_norm) if z > flag_sigma)
    return LandmarkResiduals(rows, ids_det, np.asarray(detections.t, float)[rows], offset, rae, ids, count,
                             mean_off, rms_off, rms_norm, flagged, scale, float(flag_sigma))
