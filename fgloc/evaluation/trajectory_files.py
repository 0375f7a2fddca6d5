"""Read pose files for evaluation: TUM, EuRoC ground truth CSV, and the spec's
groundtruth.csv / trajectory.csv (flight-format spec, sections 2 and 4).

Formats (detected from the content, not the name):

- **TUM** (``t x y z qx qy qz qw``, space separated, ``#`` comments), as ``evo`` reads it.
- **EuRoC** ground truth CSV: first column integer nanoseconds, then ``p_x, p_y, p_z,
  q_w, q_x, q_y, q_z`` (quaternion **w first**), more columns ignored, ``#`` header
  (``evo.tools.file_interface.read_euroc_csv_trajectory``: ``t = ns / 1e9``).
- **groundtruth.csv**: header ``t,x,y,z`` with optional ``qx,qy,qz,qw``.
- **trajectory.csv**: header starting ``t,x,y,z,roll,pitch,yaw,sigma_x,sigma_y,sigma_z``
  (roll, pitch, yaw: Z-Y-X Euler of R_L_B).

Every problem raises :class:`~fgloc.errors.FlightFormatError` naming the file and line.
Only numpy is imported here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgloc.errors import FlightFormatError
from fgloc.fileio import MAX_CSV_BYTES, read_limited
from fgloc.flight.outputs import read_tum
from fgloc.frames import euler_zyx_to_matrix, quat_to_matrix

FORMATS = ("tum", "euroc", "groundtruth", "trajectory")


@dataclass(frozen=True)
class PoseSeries:
    """Timed poses read from a file.

    t : (n,) seconds, non-decreasing; p : (n, 3) metres; R : (n, 3, 3) or None;
    sigma : (n, 3) 1-sigma per axis, metres, or None; path, format : where it came from;
    in_view : (n,) bool, a landmark was in view (trajectory.csv ``landmarks_in_view``), or None.
    """

    t: np.ndarray
    p: np.ndarray
    R: np.ndarray | None
    sigma: np.ndarray | None
    path: Path
    format: str
    in_view: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)


def _rows(path: Path, lines: list[str], start: int, sep: str | None, ncols_min: int,
          what: str) -> tuple[np.ndarray, list[int], list[str]]:
    """Parse numeric rows (skipping blanks and ``#`` comments); returns values, line numbers
    and the raw first-column strings (for exact nanosecond stamps)."""
    values, numbers, first = [], [], []
    width = None
    for no, line in enumerate(lines[start:], start=start + 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [x.strip() for x in (s.split(sep) if sep else s.split())]
        if len(parts) < ncols_min:
            raise FlightFormatError(f"{path}: line {no}: expected at least {ncols_min} {what} columns, got {len(parts)}")
        if width is None:
            width = len(parts)
        elif len(parts) != width:
            raise FlightFormatError(f"{path}: line {no}: expected {width} columns like the first row, got {len(parts)}")
        try:
            row = [float(x) for x in parts]
        except ValueError:
            raise FlightFormatError(f"{path}: line {no}: expected numbers, got {s[:60]!r}") from None
        if not all(math.isfinite(v) for v in row):
            raise FlightFormatError(f"{path}: line {no}: NaN or infinite value")
        values.append(row)
        numbers.append(no)
        first.append(parts[0])
    if not values:
        raise FlightFormatError(f"{path}: no data rows")
    return np.asarray(values, dtype=float), numbers, first


def _check_time(path: Path, t: np.ndarray, numbers: list[int]) -> None:
    """Times must not go backwards (repeated stamps are accepted, as evo accepts them: the
    real EuRoC V1_02 estimate in ``../shared/data`` repeats one)."""
    bad = np.flatnonzero(np.diff(t) < 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise FlightFormatError(f"{path}: line {numbers[k]}: time {float(t[k]):.9f} goes backwards "
                                f"(previous row has {float(t[k - 1]):.9f})")


def _quat(path: Path, q: np.ndarray, numbers: list[int]) -> np.ndarray:
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(norm < 1e-9)
    if bad.size:
        raise FlightFormatError(f"{path}: line {numbers[int(bad[0])]}: quaternion has zero norm")
    return quat_to_matrix(q)


def detect_format(path: str | Path) -> str:
    """One of ``FORMATS`` from the file's first non-blank line."""
    path = Path(path)
    return _detect(path, _read_lines(path))


def _read_lines(path: Path) -> list[str]:
    data = read_limited(path, MAX_CSV_BYTES, FlightFormatError)   # regular files only, bounded
    try:
        return data.decode("utf-8-sig").splitlines()
    except UnicodeDecodeError as exc:
        raise FlightFormatError(f"{path}: cannot read (not UTF-8 text: invalid byte at offset {exc.start})") from None


def _detect(path: Path, lines: list[str]) -> str:
    first = next((line.strip() for line in lines if line.strip()), None)
    if first is None:
        raise FlightFormatError(f"{path}: file is empty")
    low = first.lstrip("#").strip().lower().replace(" ", "")
    if low.startswith("t,x,y,z,roll,pitch,yaw"):
        return "trajectory"
    if low.startswith("t,"):
        return "groundtruth"          # a spec CSV; missing columns are reported when read
    if first.startswith("#") and "," in first and low.startswith("timestamp"):
        return "euroc"
    if not first.startswith("#") and "," in first:
        cols = first.split(",")
        if len(cols) >= 8 and cols[0].strip().isdigit():
            return "euroc"
        raise FlightFormatError(f"{path}: line 1: unknown CSV header {first[:60]!r} "
                                "(expected t,x,y,z[,...] or a EuRoC #timestamp header)")
    return "tum"


def read_poses(path: str | Path, format: str | None = None) -> PoseSeries:
    """Read a pose file (format detected unless given); see the module docstring."""
    path = Path(path)
    if format and format not in FORMATS:
        raise ValueError(f"read_poses: format must be one of {FORMATS}, got {format!r}")
    lines = _read_lines(path)                                # read once: detection and parsing
    fmt = format or _detect(path, lines)

    if fmt == "tum":                                        # the project's one TUM reader
        t, p, q = read_tum(path)
        return PoseSeries(t, p, quat_to_matrix(q), None, path, fmt)

    if fmt == "euroc":
        v, nos, _ = _rows(path, lines, 0, ",", 8, "EuRoC (timestamp_ns, p_xyz, q_wxyz)")
        t = v[:, 0] / 1e9                                   # ns -> s, as evo does
        _check_time(path, t, nos)
        q_wxyz = v[:, 4:8]
        return PoseSeries(t, v[:, 1:4], _quat(path, q_wxyz[:, [1, 2, 3, 0]], nos), None, path, fmt)

    # spec CSVs: a named header
    hdr_no = next(i for i, line in enumerate(lines) if line.strip())
    header = [h.strip() for h in lines[hdr_no].strip().split(",")]
    col = {name: i for i, name in enumerate(header)}
    need = ["t", "x", "y", "z"] + (["roll", "pitch", "yaw", "sigma_x", "sigma_y", "sigma_z"] if fmt == "trajectory" else [])
    missing = [n for n in need if n not in col]
    if missing:
        raise FlightFormatError(f"{path}: line {hdr_no + 1}: header lacks column(s) {', '.join(missing)}")
    v, nos, _ = _rows(path, lines, hdr_no + 1, ",", len(header), "")
    if v.shape[1] != len(header):
        raise FlightFormatError(f"{path}: line {nos[0]}: expected {len(header)} columns like the header, got {v.shape[1]}")
    t = v[:, col["t"]]
    _check_time(path, t, nos)
    p = v[:, [col["x"], col["y"], col["z"]]]
    R = sigma = in_view = None
    if fmt == "trajectory":
        R = euler_zyx_to_matrix(v[:, col["roll"]], v[:, col["pitch"]], v[:, col["yaw"]])
        sigma = v[:, [col["sigma_x"], col["sigma_y"], col["sigma_z"]]]
        if "landmarks_in_view" in col:
            in_view = v[:, col["landmarks_in_view"]] > 0
    elif all(k in col for k in ("qx", "qy", "qz", "qw")):
        R = _quat(path, v[:, [col["qx"], col["qy"], col["qz"], col["qw"]]], nos)
    return PoseSeries(t, p, R, sigma, path, fmt, in_view)


def landmarks_in_view(poses: PoseSeries) -> np.ndarray | None:
    """Which poses had a landmark in view: the file's own ``landmarks_in_view`` column, or,
    for an estimator's trajectory.tum, that of the trajectory.csv beside it (spec section 4)
    when its times are the same; None when nothing says."""
    if poses.in_view is not None:
        return poses.in_view
    if poses.format != "tum":
        return None
    beside = poses.path.with_name("trajectory.csv")
    if not beside.is_file():
        return None
    try:
        other = read_poses(beside)
    except (FlightFormatError, ValueError):
        return None
    if other.in_view is None or len(other) != len(poses) or not np.allclose(other.t, poses.t, rtol=0, atol=1e-6):
        return None
    return other.in_view
