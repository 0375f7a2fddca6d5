"""The thesis's landmark detection (section 5.3), kept for the speed comparison.

``cv2.findChessboardCorners`` on the full-resolution frame; after each board found, its
corners are refined, the landmark is identified and a neutral grey polygon is painted over
the sheet so the next search finds the next board; the loop ends when a search fails.  The
last, failing search is the slow part (it tries every threshold and dilation).  Ordering,
identification and PnP reuse :mod:`fgloc.vision.detector`, so both detectors produce the
same kind of result and only the search differs.  cv2 and numpy only.
"""
from __future__ import annotations

import cv2
import numpy as np

from fgloc.vision import artwork
from fgloc.vision.detector import (REJECT_REASONS, BoardDetection, Detector, DetectorConfig, FrameDetections,
                                   _as_gray, _Reject)

#: The thesis's flags: OpenCV's defaults (adaptive threshold + normalised image).
THESIS_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE


def detect_thesis(image: np.ndarray, camera, landmarks, config: DetectorConfig | None = None,
                  max_boards: int = 32) -> FrameDetections:
    """All landmarks in ``image`` the thesis's way (repeated full-resolution search).

    Parameters
    ----------
    image : (H, W) uint8 gray or (H, W, 3) BGR, the size of ``camera.image_size``.
    camera, landmarks : fgloc.flight.Camera and LandmarkMap.
    config : DetectorConfig for the shared refinement / id reading.
    max_boards : stop after this many searches (guards against a board found but not painted).
    """
    det = Detector(camera, landmarks, config)
    gray = _as_gray(image).copy()
    inner = det.geom["inner"]
    sheet_own = artwork.sheet_outline_own(det.geom["square"])
    sheet_own = np.column_stack([sheet_own, np.zeros(4)])
    boards, unknown = [], []
    rejected = dict.fromkeys(REJECT_REASONS, 0)
    grey = int(np.median(gray))
    for _ in range(max_boards):
        found, corners = cv2.findChessboardCorners(gray, inner, flags=THESIS_FLAGS)
        if not found:
            break
        pts = corners.reshape(-1, 2).astype(float)
        b: BoardDetection | None = None
        try:
            b = det._board(gray, pts)
        except _Reject as r:
            rejected[r.reason] += 1
        # paint the landmark out: the sheet outline through the pose when known, else the
        # board's corner hull grown by one square on every side
        if b is not None:
            poly = det._project(b.R_C_M, b.p_C, sheet_own)
        else:
            c = pts.mean(0)
            hull = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2)
            side = np.median(np.linalg.norm(np.diff(pts.reshape(inner[1], inner[0], 2), axis=1), axis=2))
            poly = c + (hull - c) * (1.0 + 2.5 * side / max(np.linalg.norm(hull - c, axis=1).min(), 1.0))
        cv2.fillConvexPoly(gray, np.rint(poly).astype(np.int32), grey)
        if b is not None:
            (boards if b.landmark_id in det.known_ids else unknown).append(b)
    return FrameDetections(tuple(boards), tuple(unknown), rejected)
