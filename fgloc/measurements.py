"""Landmark measurements per camera frame, in the body frame and as RAE (thesis section 4.3).

Turns detections.csv rows (corner 0 in the camera frame C, from PnP) into what both
estimators consume: per frame, the landmark ids, the body-frame vectors v_B and the
[range, azimuth, elevation] of eq. 4.25-4.27.  Only numpy here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.flightdata import repeated_id_rows
from fgloc.frames import camera_to_body
from fgloc.models import cartesian_to_rae


@dataclass(frozen=True)
class FrameMeasurements:
    """The landmarks seen in one camera frame.

    frame : int, t : float (camera clock), landmark_id : (k,) int, v_B : (k, 3) metres,
    rae : (k, 3), corners_px : (k, 12, 2) or None, rows : (k,) indices into detections.csv,
    repeated : (k,) bool, True for every row whose id appears more than once in this frame.
    """

    frame: int
    t: float
    landmark_id: np.ndarray
    v_B: np.ndarray
    rae: np.ndarray
    corners_px: np.ndarray | None
    rows: np.ndarray
    repeated: np.ndarray | None = None   # (k,) bool: this id appears more than once in the frame

    @property
    def n_repeated(self) -> int:
        """Rows of this frame whose id appears more than once in it (spec v2 allows it: a misread
        id circle; each such row is a possible outlier)."""
        return 0 if self.repeated is None else int(np.count_nonzero(self.repeated))


def frame_times(flight) -> tuple[np.ndarray, np.ndarray]:
    """(frame indices, times) of every camera frame: frames.csv when present, else the
    distinct frames of detections.csv."""
    if flight.frames is not None:
        return np.asarray(flight.frames.frame, int), np.asarray(flight.frames.t, float)
    det = flight.detections
    frames, idx = np.unique(np.asarray(det.frame, int), return_index=True)
    return frames, np.asarray(det.t, float)[idx]


def group_by_frame(detections, camera, known_ids=None) -> tuple[dict[int, FrameMeasurements], np.ndarray]:
    """Detections grouped per frame -> ({frame: FrameMeasurements}, unknown-id row indices).

    Rows whose ``landmark_id`` is not in ``known_ids`` (when given) are left out and their
    row indices returned, so callers can count and report them.  Rows that repeat an id within
    their frame are kept and flagged in ``FrameMeasurements.repeated``
    (:func:`repeated_id_rows`).
    """
    if detections is None or len(detections.frame) == 0:
        return {}, np.zeros(0, int)
    ids = np.asarray(detections.landmark_id, int)
    keep = np.ones(len(ids), bool) if known_ids is None else np.isin(ids, list(known_ids))
    repeated = np.zeros(len(ids), bool)
    repeated[repeated_id_rows(detections)] = True
    v_B = camera_to_body(detections.p_C, camera.R_body_camera, camera.t_body_camera)
    rae = cartesian_to_rae(v_B)
    out: dict[int, FrameMeasurements] = {}
    frames = np.asarray(detections.frame, int)
    kept = np.flatnonzero(keep)
    order = kept[np.argsort(frames[kept], kind="stable")]       # by frame, rows ascending within
    starts = np.flatnonzero(np.diff(frames[order])) + 1
    for rows in np.split(order, starts) if len(order) else ():
        f = frames[rows[0]]
        out[int(f)] = FrameMeasurements(
            frame=int(f), t=float(detections.t[rows[0]]), landmark_id=ids[rows], v_B=v_B[rows],
            rae=rae[rows],
            corners_px=None if detections.corners_px is None else detections.corners_px[rows],
            rows=rows, repeated=repeated[rows])
    return out, np.flatnonzero(~keep)
