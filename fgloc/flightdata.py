"""The contents of a flight as data: camera, landmarks, telemetry, frames, detections, ground
truth, flight.yaml and the :class:`Flight` that holds them (flight-format spec, sections 1-3).

The vocabulary every stage shares: the readers of :mod:`fgloc.flight` and
:mod:`fgloc.telemetry` return these, the detector, the simulator and both estimators take
them.  Frozen dataclasses of numpy arrays in the spec's units (metres, seconds, radians);
only numpy here (and :func:`fgloc.frames.rot_z` for the landmark corners).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fgloc.frames import rot_z


@dataclass(frozen=True)
class Camera:
    """camera.yaml: pinhole intrinsics, OpenCV distortion and the mounting in the body."""

    image_size: tuple[int, int]          # width, height, pixels
    K: np.ndarray                        # (3, 3)
    dist: np.ndarray                     # (5,) k1, k2, p1, p2, k3
    R_body_camera: np.ndarray            # (3, 3)
    t_body_camera: np.ndarray            # (3,), metres
    pixel_sigma: float | None = None     # corner noise, pixels (1 sigma)
    distortion_model: str = "plumb_bob"  # plumb_bob (k1, k2, p1, p2[, k3..]) or equidistant (k1..k4)
    readout_time: float = 0.0            # s from row 0 to the last row (0: global shutter)
    exposure_time: float | None = None   # s, for motion blur; None when not known
    mounting_sigma: float | None = None  # rad per axis (v3): how well R_body_camera is known
    intrinsics_sigma: np.ndarray | None = None  # (4 + len(dist),) 1 sigma of fx, fy, cx, cy, then each dist
                                                 # coefficient (spec v3): the calibration's own; None: unknown

    def row_time(self, v) -> np.ndarray:
        """Seconds after the frame stamp at which pixel row ``v`` (pixels from the top) was
        exposed (spec section 1, rolling shutter): ``readout_time * v / image_height``."""
        return self.readout_time * np.asarray(v, float) / float(self.image_size[1])


@dataclass(frozen=True)
class Landmark:
    id: int
    position: np.ndarray                 # (3,) corner 0 in L, metres
    yaw: float = 0.0                     # landmark x axis from X_L about Z_L, radians


@dataclass(frozen=True)
class LandmarkMap:
    """landmarks.yaml."""

    square_size: float                   # metres
    squares: tuple[int, int]             # columns, rows of squares
    id_bits: int
    landmarks: tuple[Landmark, ...]
    placement_sigma: float | None = None
    origin_lla: np.ndarray | None = None  # (3,) v3: L's origin in WGS-84: lat, lon degrees, height m
    o_la: float | None = None            # v3: O_LA as surveyed, radians (spec section 1)

    def by_id(self) -> dict[int, Landmark]:
        return {lm.id: lm for lm in self.landmarks}

    def corners_own(self) -> np.ndarray:
        """(n_corners, 3) inner corners in the landmark's own axes, spec section 3 order
        (k = cols_inner * r + c)."""
        ci, ri = self.squares[0] - 1, self.squares[1] - 1
        r, c = np.divmod(np.arange(ci * ri), ci)
        return np.stack([c * self.square_size, r * self.square_size, np.zeros(ci * ri)], axis=1)

    def corners_L(self, landmark_id: int) -> np.ndarray:
        """(n_corners, 3) inner corners of one landmark in L."""
        lm = self.by_id()[landmark_id]
        return self.corners_own() @ rot_z(lm.yaw).T + lm.position


@dataclass(frozen=True)
class Telemetry:
    """telemetry.csv (or a MAVLink log read into the same content)."""

    t: np.ndarray                        # (n,) seconds, strictly increasing
    v_ned: np.ndarray                    # (n, 3) m/s
    rpy: np.ndarray                      # (n, 3) roll, pitch, yaw (FRD in NED), radians
    heading: np.ndarray | None = None    # (n,) compass, radians from north, clockwise
    lla: np.ndarray | None = None        # (n, 3) lat, lon (radians, spec section 1), alt (metres)
    source: str = "telemetry.csv"
    rates_frd: np.ndarray | None = None  # (n, 3) p, q, r: body rates about FRD x, y, z, rad/s
    unix_offset: float | None = None     # s, telemetry time + this = UTC (a log's GPS / system time), when known


@dataclass(frozen=True)
class Frames:
    """frames.csv."""

    frame: np.ndarray                    # (n,) int
    t: np.ndarray                        # (n,) seconds
    file: tuple[str, ...]


@dataclass(frozen=True)
class Detections:
    """detections.csv: one row per landmark seen per frame."""

    frame: np.ndarray                    # (m,) int
    t: np.ndarray                        # (m,) seconds
    landmark_id: np.ndarray              # (m,) int
    p_C: np.ndarray                      # (m, 3) corner 0 in camera frame C, metres
    corners_px: np.ndarray | None = None  # (m, 12, 2) pixels, or None when the columns are absent


def repeated_id_rows(detections) -> np.ndarray:
    """Indices (ascending) of the detections.csv rows whose landmark id appears more than once
    in their frame -- every occurrence, since none of them can be told right from the image.

    The flight format (v2) allows such rows (a misread id circle in another tool's detector);
    estimators treat them as possibly wrong ids and report their number as
    ``repeated_id_detections``.
    """
    if detections is None or len(detections.frame) == 0:
        return np.zeros(0, int)
    pairs = np.stack([np.asarray(detections.frame, np.int64), np.asarray(detections.landmark_id, np.int64)], axis=1)
    _, inverse, counts = np.unique(pairs, axis=0, return_inverse=True, return_counts=True)
    return np.flatnonzero(counts[np.ravel(inverse)] > 1)


@dataclass(frozen=True)
class GroundTruth:
    """groundtruth.csv."""

    t: np.ndarray                        # (n,)
    p_L: np.ndarray                      # (n, 3)
    q_L_B: np.ndarray | None = None      # (n, 4) qx, qy, qz, qw


@dataclass(frozen=True)
class FlightMeta:
    """flight.yaml (all optional)."""

    name: str | None = None
    notes: str | None = None
    files: dict[str, str] = field(default_factory=dict)   # overrides of file names
    time_offset: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)
    time_origin_unix: float | None = None   # Unix time (UTC s) of camera-clock t = 0, when known


@dataclass(frozen=True)
class Flight:
    root: Path
    camera: Camera
    landmarks: LandmarkMap
    telemetry: Telemetry
    frames: Frames | None = None
    detections: Detections | None = None
    groundtruth: GroundTruth | None = None
    meta: FlightMeta = field(default_factory=FlightMeta)
