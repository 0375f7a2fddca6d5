"""Read and write the flight folder (flight-format spec, sections 2 and 4), strictly.

CONTRACT (dataclasses below are fixed; reader/writer bodies are being implemented).
Every reader raises :class:`~fgloc.errors.FlightFormatError` naming the file, the line
number or key and what was expected; writers write to a temporary file and rename.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Camera:
    """camera.yaml: pinhole intrinsics, OpenCV distortion and the mounting in the body."""

    image_size: tuple[int, int]          # width, height, pixels
    K: np.ndarray                        # (3, 3)
    dist: np.ndarray                     # (5,) k1, k2, p1, p2, k3
    R_body_camera: np.ndarray            # (3, 3)
    t_body_camera: np.ndarray            # (3,), metres
    pixel_sigma: float | None = None     # corner noise, pixels (1 sigma)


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
        from fgloc.frames import rot_z
        lm = self.by_id()[landmark_id]
        return self.corners_own() @ rot_z(lm.yaw).T + lm.position


@dataclass(frozen=True)
class Telemetry:
    """telemetry.csv (or a MAVLink log read into the same content)."""

    t: np.ndarray                        # (n,) seconds, strictly increasing
    v_ned: np.ndarray                    # (n, 3) m/s
    rpy: np.ndarray                      # (n, 3) roll, pitch, yaw (FRD in NED), radians
    heading: np.ndarray | None = None    # (n,) compass, radians from north, clockwise
    lla: np.ndarray | None = None        # (n, 3) lat, lon, alt
    source: str = "telemetry.csv"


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


# --------------------------------------------------------------------------- API (contract)
# Readers: each takes a path and returns the dataclass above, raising FlightFormatError.
# Writers: each takes the dataclass and a path, writes atomically, returns the path.
#
#   read_flight(root) -> Flight            write_flight(flight, root) -> Path
#   read_camera(path) -> Camera            write_camera(camera, path)
#   read_landmarks(path) -> LandmarkMap    write_landmarks(landmarks, path)
#   read_telemetry(path) -> Telemetry      write_telemetry(telemetry, path)   (csv; .tlog/.bin
#                                           dispatch to fgloc.telemetry.read_log)
#   read_frames(path) -> Frames            write_frames(frames, path)
#   read_detections(path) -> Detections    write_detections(detections, path)
#   read_groundtruth(path) -> GroundTruth  write_groundtruth(gt, path)
#   read_flight_meta(path) -> FlightMeta   write_flight_meta(meta, path)
#   write_estimator_outputs(trajectory, out_dir, summary: dict) -> Path      (spec section 4:
#       trajectory.tum, trajectory.csv, summary.json, all atomic)
#   read_trajectory_csv(path) -> Trajectory, read_tum(path) -> (t, p, q)
