"""Read and write the flight folder (flight-format spec, sections 2 and 4), strictly.

Every reader raises :class:`~fgloc.errors.FlightFormatError` (a MAVLink log in place of
telemetry.csv: :class:`~fgloc.errors.TelemetryError`) -- and no other exception, whatever
the bytes -- naming the file, the physical line number (1-based: the header is line 1
unless comment lines precede it) or YAML key, and what was expected.  Writers write to a
temporary file and rename (:mod:`fgloc.atomic`), and format floats with ``repr`` so
write -> read is bit-equal.  Units are the spec's (section 1): metres, seconds, radians --
telemetry ``lat,lon`` too (a value beyond +-pi/2 / +-2 pi, i.e. degrees, is refused).

API::

    read_flight(root) -> Flight            write_flight(flight, root) -> Path
    read_camera(path) -> Camera            write_camera(camera, path)
    read_landmarks(path) -> LandmarkMap    write_landmarks(landmarks, path)
    read_telemetry(path) -> Telemetry      write_telemetry(telemetry, path)  (.tlog/.bin ->
                                            fgloc.telemetry.read_log)
    read_frames(path) -> Frames            write_frames(frames, path)
    read_detections(path) -> Detections    write_detections(detections, path)
    read_groundtruth(path) -> GroundTruth  write_groundtruth(gt, path)
    read_flight_meta(path) -> FlightMeta   write_flight_meta(meta, path)
    write_estimator_outputs(trajectory, out_dir, summary) -> Path   (spec section 4)
    read_trajectory_csv(path) -> Trajectory, read_tum(path) -> (t, p, q), read_summary(path)
    describe_flight(flight) -> list[str]   (what ``fgloc check`` prints)

CSV conventions (where the spec is silent):

- UTF-8 (a BOM is accepted), LF or CRLF line endings, final newline optional;
- lines that are blank or whose first non-space character is ``#`` are comments, anywhere
  (line numbers in messages still count them);
- columns are found by name in any order; cells are stripped of surrounding spaces; unknown
  columns are ignored; standard CSV quoting is understood (file names with commas);
- numbers are decimal literals (``3``, ``-0.5``, ``1e-05``); ``nan``/``inf`` are rejected
  (except NaN sigmas in an estimator's trajectory.csv); integer columns also accept
  integral floats such as ``3.0`` (pandas writes those).

YAML: keys are checked strictly (an unknown key in camera.yaml or landmarks.yaml is an
error, catching typos; flight.yaml keeps unknown keys in ``FlightMeta.extra``); numbers may
be YAML ints/floats or plain numeric strings such as ``1e-05`` (YAML 1.1 reads those as
strings, YAML 1.2 writers emit them).
"""
from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fgloc.atomic import write_text
from fgloc.errors import FlightFormatError
from fgloc.fileio import MAX_CSV_BYTES, MAX_LOG_BYTES, MAX_JSON_BYTES, MAX_YAML_BYTES, check_regular, read_limited
from fgloc.frames import euler_zyx_to_matrix, rot_z
from fgloc.trajectory import Trajectory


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


# --------------------------------------------------------------------------- conventions
#: The flight folder's file names (spec section 2); ``flight.yaml`` ``files:`` may override each.
DEFAULT_FILES = {
    "camera": "camera.yaml",
    "landmarks": "landmarks.yaml",
    "telemetry": "telemetry.csv",
    "frames": "frames.csv",
    "images": "images",
    "detections": "detections.csv",
    "groundtruth": "groundtruth.csv",
}
#: MAVLink logs accepted in place of telemetry.csv, in order of preference.
TELEMETRY_LOGS = ("telemetry.tlog", "telemetry.bin")
LOG_SUFFIXES = (".tlog", ".bin")

TELEMETRY_COLUMNS = ("t", "vn", "ve", "vd", "roll", "pitch", "yaw")
FRAMES_COLUMNS = ("frame", "t", "file")
DETECTIONS_COLUMNS = ("frame", "t", "landmark_id", "x_c", "y_c", "z_c")
GROUNDTRUTH_COLUMNS = ("t", "x", "y", "z")
QUAT_COLUMNS = ("qx", "qy", "qz", "qw")
LLA_COLUMNS = ("lat", "lon", "alt")
RATE_COLUMNS = ("p", "q", "r")     # spec v2: FRD body rates, rad/s
#: lat, lon are radians (spec section 1: radians unless a column name says otherwise); a value
#: beyond these bounds is not an angle in radians (most likely degrees) and is refused.
LATLON_LIMITS = {"lat": math.pi / 2, "lon": 2 * math.pi}
#: trajectory.csv (spec section 4): the required head, then the columns fgloc adds.
TRAJECTORY_COLUMNS = ("t", "x", "y", "z", "roll", "pitch", "yaw", "sigma_x", "sigma_y", "sigma_z")
TRAJECTORY_EXTRA_COLUMNS = ("sigma_roll", "sigma_pitch", "sigma_yaw", "landmarks_in_view")
SUMMARY_KEYS = ("estimator", "landmark_alignment_angle", "landmark_alignment_sigma", "frames",
                "frames_with_landmarks")

#: OpenCV distortion vector lengths accepted in camera.yaml (4 is padded with k3 = 0).
DIST_LENGTHS = (4, 5, 8, 12, 14)
#: Format tolerances (properties of the file format, not tuning knobs).
ROTATION_TOL = 1e-5         # max |R^T R - I| and |det R - 1| for camera.yaml R_body_camera
QUAT_NORM_TOL = 1e-3        # max | |q| - 1 | for groundtruth.csv quaternions
TUM_QUAT_NORM_TOL = 1e-2    # trajectory.tum written by other tools, often with 4 decimals
FRAME_TIME_TOL = 1e-3       # s, detections.csv t vs frames.csv t of the same frame
_MAX_INT = 2**53            # integers must be exactly representable as float64

#: Physical plausibility (what a flight of a small multi-rotor over printed landmarks can be).
#: A value outside is refused by the reader, naming file, line and key: it is a typo, a unit
#: mistake or damage, and every estimator is guaranteed finite arithmetic on what passes.
#: Bounds are generous (orders of magnitude beyond any real flight), never tuning knobs.
PLAUSIBLE = {
    "time": 1e10,              # s, |t|, |time_offset| (Unix seconds until the year 2286)
    "speed": 200.0,            # m/s, |vn|, |ve|, |vd| (the telemetry import drops faster samples too)
    "rate": 50.0,              # rad/s, |p|, |q|, |r| (gyros saturate near 35 rad/s)
    "altitude": 1e5,           # m, |alt| of lat,lon,alt
    "position": 1e5,           # m, |x|, |y|, |z| of landmarks and ground truth in L
    "camera_distance": 1e4,    # m, |x_c|, |y_c|, z_c of a detected landmark
    "min_depth": 1e-3,         # m, the smallest z_c of a landmark in front of the camera
    "body_camera": 10.0,       # m, |t_body_camera|
    "image_side": 100000,      # px, width and height
    "focal_min": 0.05,         # x max(width, height): beyond a 220 deg fisheye
    "focal_max": 1000.0,       # x max(width, height): beyond any telephoto lens
    "distortion": 1e4,         # |k1..|, OpenCV rational models included
    "pixel_sigma": (1e-4, 1e3),  # px
    "shutter": 10.0,           # s, readout_time and exposure_time
    "square_size": (1e-3, 100.0),  # m
    "squares": 100,            # columns, rows of squares of a board
    "placement_sigma": (1e-6, 100.0),  # m
    "pixel": 1e6,              # px, |u|, |v| of a corner (then within one image size of the frame)
}
_ANGLE_TOL = 1e-6              # rad, slack on the angle ranges below (rounding in logs)


_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_NUMBER = re.compile(_NUM)
_NUMBER_COLUMN = re.compile(rf"(?:{_NUM}\n)*{_NUM}")
_NAN = re.compile(r"[+-]?nan", re.IGNORECASE)
_CORNER = re.compile(r"([uv])(\d+)")


# --------------------------------------------------------------------------- text / CSV core
def _err(path, msg, line=None, column=None, key=None) -> FlightFormatError:
    where = str(path)
    if line is not None:
        where += f": line {line}"
    if column is not None:
        where += f", column '{column}'"
    if key is not None:
        where += f", key '{key}'"
    return FlightFormatError(f"{where}: {msg}")


def _show(value, limit=40) -> str:
    try:
        s = repr(value)
    except Exception:  # e.g. an int too long to print
        s = f"<{type(value).__name__}>"
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _read_text(path: Path, limit: int = MAX_CSV_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (at most ``limit`` bytes; FIFOs, devices
    and folders refused at once, :mod:`fgloc.fileio`)."""
    data = read_limited(path, limit, FlightFormatError)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise _err(path, f"not UTF-8 text (invalid byte at offset {exc.start})", line=line) from None


@dataclass
class _Table:
    """A parsed CSV file: header names -> column index, data rows with their line numbers."""

    path: Path
    header_line: int
    columns: dict[str, int]
    rows: list[list[str]]
    lines: list[int]

    def __len__(self):
        return len(self.rows)

    def has(self, name):
        return name in self.columns

    def _cells(self, name):
        j = self.columns[name]
        return [r[j] for r in self.rows]

    def floats(self, name, allow_nan=False, what=None) -> np.ndarray:
        cells = self._cells(name)
        if not cells:
            return np.zeros(0)
        if _NUMBER_COLUMN.fullmatch("\n".join(cells)):       # fast path: one regex per column
            values = np.array(cells, dtype=float)
            if np.all(np.isfinite(values)):
                return values
        out = np.empty(len(cells))
        for i, c in enumerate(cells):
            if _NUMBER.fullmatch(c):
                v = float(c)
                if not math.isfinite(v):
                    raise _err(self.path, f"number out of range, got {_show(c)}", self.lines[i], name)
            elif allow_nan and _NAN.fullmatch(c):
                v = math.nan
            else:
                what = what or ("a number or nan" if allow_nan else "a finite number")
                raise _err(self.path, f"expected {what}, got {_show(c)}", self.lines[i], name)
            out[i] = v
        return out

    def limit(self, name, values, lo, hi, unit="", why=""):
        """Refuse the first value of column ``name`` outside [lo, hi] (physical plausibility)."""
        values = np.asarray(values, float)
        bad = np.flatnonzero(~((values >= lo) & (values <= hi)))
        if len(bad):
            i = int(bad[0])
            raise _err(self.path, f"{name} = {float(values[i])!r} is outside the plausible range "
                       f"[{lo:g}, {hi:g}]{' ' + unit if unit else ''}{'; ' + why if why else ''}",
                       self.lines[i], name)
        return values

    def ints(self, name, minimum=None) -> np.ndarray:
        what = "an integer" if minimum is None else f"an integer >= {minimum}"
        values = self.floats(name, what=what)
        bad = (values != np.round(values)) | (np.abs(values) > _MAX_INT)
        if minimum is not None:
            bad |= values < minimum
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise _err(self.path, f"expected {what}, got {_show(self._cells(name)[i])}", self.lines[i], name)
        return values.astype(np.int64)

    def strings(self, name) -> list[str]:
        return self._cells(name)

    def require_group(self, names, what):
        """All of ``names`` or none: returns True when present."""
        present = [n for n in names if n in self.columns]
        if present and len(present) != len(names):
            missing = [n for n in names if n not in self.columns]
            raise _err(self.path, f"{what}: columns {','.join(names)} come all or none; missing "
                       f"{','.join(missing)}", self.header_line)
        return bool(present)

    def increasing(self, name, values, strict=True):
        d = np.diff(values)
        bad = d <= 0 if strict else d < 0
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0]) + 1
            rel = "after" if strict else "at or after"
            raise _err(self.path, f"{name} = {float(values[i])!r} is not {rel} {float(values[i - 1])!r} on line "
                       f"{self.lines[i - 1]}; expected {'strictly increasing' if strict else 'non-decreasing'} "
                       f"{name}", self.lines[i], name)

    def min_rows(self, n, what="data rows"):
        if len(self.rows) < n:
            raise _err(self.path, f"expected at least {n} {what}, got {len(self.rows)}")


def _split_lines(text: str):
    """(line number, line) for every non-blank, non-comment line; LF or CRLF endings."""
    for n, raw in enumerate(text.split("\n"), 1):
        line = raw[:-1] if raw.endswith("\r") else raw
        s = line.strip()
        if s and not s.startswith("#"):
            yield n, line


def _read_csv(path: Path, required) -> _Table:
    text = _read_text(path)
    header, header_line, rows, lines = None, 0, [], []
    for n, line in _split_lines(text):
        if "\r" in line:
            raise _err(path, "carriage return inside a line (expected LF or CRLF line endings)", n)
        if '"' not in line:
            cells = line.split(",")
        else:                                   # quoted cells (e.g. a file name with a comma)
            try:
                cells = next(csv.reader([line], strict=True))
            except (csv.Error, StopIteration) as exc:
                raise _err(path, f"malformed CSV ({exc})", n) from None
        cells = [c.strip() for c in cells]
        if header is None:
            header, header_line = cells, n
            continue
        if len(cells) != len(header):
            raise _err(path, f"expected {len(header)} comma-separated cells as in the header "
                       f"(line {header_line}), got {len(cells)}", n)
        rows.append(cells)
        lines.append(n)
    if header is None:
        raise _err(path, f"no header, expected a first line '{','.join(required)}'")
    columns = {}
    for j, name in enumerate(header):
        if not name:
            raise _err(path, f"empty column name (column {j + 1}) in the header", header_line)
        if name in columns:
            raise _err(path, f"duplicate column {_show(name)} in the header", header_line)
        columns[name] = j
    missing = [c for c in required if c not in columns]
    if len(missing) == len(required):
        raise _err(path, f"expected a header line '{','.join(required)}', got {_show(','.join(header), 60)}",
                   header_line)
    if missing:
        raise _err(path, f"missing column(s) {','.join(missing)}; expected a header with "
                   f"{','.join(required)}", header_line)
    return _Table(path, header_line, columns, rows, lines)


def _csv_text(header, columns) -> str:
    """CSV text from a header and per-column lists of already formatted cells."""
    lines = [",".join(header)]
    lines.extend(",".join(row) for row in zip(*columns))
    return "\n".join(lines) + "\n"


def _floats_cells(a) -> list[str]:
    """``repr`` of each float: the shortest text that reads back bit-equal."""
    return [repr(v) for v in np.asarray(a, dtype=float).tolist()]


def _ints_cells(a) -> list[str]:
    return [str(int(v)) for v in np.asarray(a).tolist()]


def _finite(name, *arrays):
    for a in arrays:
        if a is not None and not np.all(np.isfinite(np.asarray(a, dtype=float))):
            raise ValueError(f"{name}: contains NaN or inf; the flight format allows finite numbers only")


# --------------------------------------------------------------------------- YAML core
def _key_text(keys) -> str:
    out = ""
    for k in keys:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out


class _Yaml:
    """A YAML file's data plus the line of every key path, for messages."""

    def __init__(self, path: Path):
        self.path = path
        text = _read_text(path, MAX_YAML_BYTES)
        loader = None
        try:                                    # one parse: the node tree (lines), then its data
            loader = yaml.SafeLoader(text)      # (its reader already rejects bad characters)
            node = loader.get_single_node()
            self.data = None if node is None else loader.construct_document(node)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = mark.line + 1 if mark is not None else None
            if line is None and isinstance(getattr(exc, "position", None), int):     # ReaderError
                line = text[: exc.position].count("\n") + 1
            problem = getattr(exc, "problem", None) or getattr(exc, "reason", None) or str(exc).splitlines()[0]
            raise _err(path, f"not valid YAML ({problem})", line) from None
        except Exception as exc:  # constructor errors (bad dates, huge ints), deep nesting
            raise _err(path, f"not valid YAML ({type(exc).__name__}: {_show(str(exc), 80)})") from None
        finally:
            if loader is not None:
                loader.dispose()
        self.lines: dict[tuple, int] = {}
        self._walk(node, (), set())

    def _walk(self, node, keys, seen):
        if node is None or id(node) in seen or len(keys) > 4:
            return
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode):
                    self.lines[keys + (k.value,)] = k.start_mark.line + 1
                    self._walk(v, keys + (k.value,), seen)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                self.lines[keys + (i,)] = v.start_mark.line + 1
                self._walk(v, keys + (i,), seen)

    def error(self, keys, msg) -> FlightFormatError:
        keys = tuple(keys)
        line = None
        for n in range(len(keys), 0, -1):
            if keys[:n] in self.lines:
                line = self.lines[keys[:n]]
                break
        return _err(self.path, msg, line, key=_key_text(keys) if keys else None)

    def mapping(self, value, keys=(), allowed=None, required=()) -> dict:
        if value is None and not keys:
            value = {}
        if not isinstance(value, dict):
            where = "" if keys else " at the top level"
            raise self.error(keys, f"expected a mapping{where}, got {type(value).__name__}")
        for k in value:
            if not isinstance(k, str):
                raise self.error(keys, f"keys must be names, got {_show(k)}")
            if allowed is not None and k not in allowed:
                raise self.error(tuple(keys) + (k,), f"unknown key (expected one of: {', '.join(allowed)})")
        for k in required:
            if k not in value:
                raise self.error(keys, f"missing key '{k}'" if keys else f"missing key '{k}'")
        return value

    def number(self, value, keys, positive=False, lo=None, hi=None, unit="", why="") -> float:
        if isinstance(value, bool):
            raise self.error(keys, f"expected a number, got {_show(value)}")
        try:
            if isinstance(value, (int, float)):
                v = float(value)
            elif isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
                v = float(value.strip())   # e.g. '1e-05', which YAML 1.1 reads as a string
            else:
                raise self.error(keys, f"expected a number, got {_show(value)}")
        except OverflowError:
            raise self.error(keys, "number out of range") from None
        if not math.isfinite(v):
            raise self.error(keys, f"expected a finite number, got {_show(value)}")
        if positive and not v > 0:
            raise self.error(keys, f"expected a positive number, got {_show(value)}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            rng = f"[{-math.inf if lo is None else lo:g}, {math.inf if hi is None else hi:g}]"
            raise self.error(keys, f"{v!r} is outside the plausible range {rng}{' ' + unit if unit else ''}"
                             f"{'; ' + why if why else ''}")
        return v

    def integer(self, value, keys, minimum=None) -> int:
        v = self.number(value, keys)
        if v != round(v) or abs(v) > _MAX_INT:
            raise self.error(keys, f"expected an integer, got {_show(value)}")
        if minimum is not None and v < minimum:
            raise self.error(keys, f"expected an integer >= {minimum}, got {_show(value)}")
        return int(v)

    def vector(self, value, keys, lengths, bound=None, unit="") -> np.ndarray:
        lengths = (lengths,) if isinstance(lengths, int) else tuple(lengths)
        if not isinstance(value, list) or len(value) not in lengths:
            got = f"a list of {len(value)}" if isinstance(value, list) else type(value).__name__
            want = " or ".join(map(str, lengths))
            raise self.error(keys, f"expected a list of {want} numbers, got {got}")
        lo = None if bound is None else -bound
        return np.array([self.number(v, tuple(keys) + (i,), lo=lo, hi=bound, unit=unit) for i, v in enumerate(value)],
                        dtype=float)

    def matrix(self, value, keys, rows, cols, bound=None) -> np.ndarray:
        if not isinstance(value, list) or len(value) != rows:
            got = f"{len(value)} rows" if isinstance(value, list) else type(value).__name__
            raise self.error(keys, f"expected a {rows}x{cols} matrix (a list of {rows} lists), got {got}")
        return np.stack([self.vector(r, tuple(keys) + (i,), cols, bound) for i, r in enumerate(value)])

    def string(self, value, keys, allow_none=True) -> str | None:
        if value is None and allow_none:
            return None
        if not isinstance(value, str) or (not allow_none and not value.strip()):
            raise self.error(keys, f"expected a string (quote it), got {_show(value)}")
        return value


def _yfloat(x) -> str:
    """A float as a YAML 1.1 float literal that reads back bit-equal."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write non-finite {x!r} to the flight format")
    r = repr(x)
    if "e" in r and "." not in r:
        r = r.replace("e", ".0e", 1)
    return r


def _yvec(a) -> str:
    return "[" + ", ".join(_yfloat(v) for v in np.asarray(a, float).ravel()) + "]"


def _ymat(a) -> str:
    return "[" + ", ".join(_yvec(r) for r in np.asarray(a, float)) + "]"


# --------------------------------------------------------------------------- camera.yaml
CAMERA_KEYS = ("image_size", "K", "dist", "R_body_camera", "t_body_camera", "pixel_sigma",
               "distortion_model", "readout_time", "exposure_time")
#: camera.yaml ``distortion_model`` (spec v2) -> the distortion vector lengths it accepts.
DISTORTION_MODELS = {"plumb_bob": DIST_LENGTHS, "equidistant": (4,)}


def read_camera(path) -> Camera:
    """Read camera.yaml (spec section 2).

    ``dist`` may have any OpenCV length (4, 5, 8, 12, 14); 4 is padded to 5 with k3 = 0.
    ``t_body_camera`` is optional (default zero: the body origin at the camera centre).
    ``R_body_camera`` must be a proper rotation (orthonormal to 1e-5, det +1).  ``K`` must
    be upper triangular with positive focal lengths and K[2, 2] = 1.
    """
    y = _Yaml(Path(path))
    d = y.mapping(y.data, (), CAMERA_KEYS, ("image_size", "K", "dist", "R_body_camera"))
    if not isinstance(d["image_size"], list) or len(d["image_size"]) != 2:
        raise y.error(("image_size",), f"expected [width, height], got {_show(d['image_size'])}")
    size = tuple(y.integer(v, ("image_size", i), minimum=1) for i, v in enumerate(d["image_size"]))
    for i, v in enumerate(size):
        if v > PLAUSIBLE["image_side"]:
            raise y.error(("image_size", i), f"{v} px is outside the plausible range [1, {PLAUSIBLE['image_side']}]")
    K = y.matrix(d["K"], ("K",), 3, 3)
    if not (K[0, 0] > 0 and K[1, 1] > 0 and K[1, 0] == 0 and K[2, 0] == 0 and K[2, 1] == 0 and K[2, 2] == 1):
        raise y.error(("K",), "expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
    side = max(size)
    f_lo, f_hi = PLAUSIBLE["focal_min"] * side, PLAUSIBLE["focal_max"] * side
    for (i, j), name in (((0, 0), "fx"), ((1, 1), "fy")):
        if not f_lo <= K[i, j] <= f_hi:
            raise y.error(("K", i, j), f"{name} = {float(K[i, j])!r} px is outside the plausible range [{f_lo:g}, {f_hi:g}] "
                          f"px for a {size[0]}x{size[1]} image (focal length against image size)")
    for (i, j), name, n in (((0, 2), "cx", size[0]), ((1, 2), "cy", size[1])):
        if not -n <= K[i, j] <= 2 * n:
            raise y.error(("K", i, j), f"{name} = {float(K[i, j])!r} px is outside the plausible range [{-n}, {2 * n}] px "
                          f"for a {size[0]}x{size[1]} image")
    if abs(K[0, 1]) > K[0, 0]:
        raise y.error(("K", 0, 1), f"skew {float(K[0, 1])!r} px is larger than fx = {float(K[0, 0])!r}")
    model = y.string(d.get("distortion_model"), ("distortion_model",)) or "plumb_bob"
    if model not in DISTORTION_MODELS:
        raise y.error(("distortion_model",), f"expected one of {', '.join(DISTORTION_MODELS)}, got {_show(model)}")
    dist = y.vector(d["dist"], ("dist",), DISTORTION_MODELS[model], PLAUSIBLE["distortion"])
    if model == "plumb_bob" and len(dist) == 4:
        dist = np.append(dist, 0.0)
    R = y.matrix(d["R_body_camera"], ("R_body_camera",), 3, 3, bound=1.5)     # a rotation's entries
    ortho = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if ortho > ROTATION_TOL or abs(np.linalg.det(R) - 1.0) > ROTATION_TOL:
        raise y.error(("R_body_camera",), f"expected a rotation matrix (orthonormal, det +1); "
                      f"max |R^T R - I| = {ortho:.3g}, det = {np.linalg.det(R):.6g}")
    t = (y.vector(d["t_body_camera"], ("t_body_camera",), 3, PLAUSIBLE["body_camera"], "m")
         if "t_body_camera" in d else np.zeros(3))
    sigma = d.get("pixel_sigma")
    lo, hi = PLAUSIBLE["pixel_sigma"]
    sigma = None if sigma is None else y.number(sigma, ("pixel_sigma",), positive=True, lo=lo, hi=hi, unit="px")
    readout = 0.0 if d.get("readout_time") is None else y.number(d["readout_time"], ("readout_time",))
    if readout < 0:
        raise y.error(("readout_time",), f"expected seconds >= 0 (0: global shutter), got {readout!r}")
    readout = y.number(readout, ("readout_time",), hi=PLAUSIBLE["shutter"], unit="s")
    exposure = None if d.get("exposure_time") is None else y.number(d["exposure_time"], ("exposure_time",))
    if exposure is not None and exposure < 0:
        raise y.error(("exposure_time",), f"expected seconds >= 0, got {exposure!r}")
    if exposure is not None:
        exposure = y.number(exposure, ("exposure_time",), hi=PLAUSIBLE["shutter"], unit="s")
    return Camera(image_size=size, K=K, dist=dist, R_body_camera=R, t_body_camera=t, pixel_sigma=sigma,
                  distortion_model=model, readout_time=readout, exposure_time=exposure)


def write_camera(camera: Camera, path) -> Path:
    """Write camera.yaml atomically (floats exact: ``repr``)."""
    if camera.distortion_model not in DISTORTION_MODELS:
        raise ValueError(f"Camera.distortion_model: expected one of {tuple(DISTORTION_MODELS)}, "
                         f"got {camera.distortion_model!r}")
    lengths = DISTORTION_MODELS[camera.distortion_model]
    if len(np.ravel(camera.dist)) not in lengths:
        raise ValueError(f"Camera.dist: expected {lengths} coefficients, got {len(np.ravel(camera.dist))}")
    w, h = camera.image_size
    text = (f"image_size: [{int(w)}, {int(h)}]          # width, height in pixels\n"
            f"K: {_ymat(camera.K)}\n"
            f"dist: {_yvec(camera.dist)}\n"
            f"R_body_camera: {_ymat(camera.R_body_camera)}\n"
            f"t_body_camera: {_yvec(camera.t_body_camera)}\n")
    if camera.pixel_sigma is not None:
        text += f"pixel_sigma: {_yfloat(camera.pixel_sigma)}\n"
    if camera.distortion_model != "plumb_bob":
        text += f"distortion_model: {camera.distortion_model}\n"
    if camera.readout_time:
        text += f"readout_time: {_yfloat(camera.readout_time)}\n"
    if camera.exposure_time is not None:
        text += f"exposure_time: {_yfloat(camera.exposure_time)}\n"
    return write_text(path, text)


# --------------------------------------------------------------------------- landmarks.yaml
LANDMARKS_KEYS = ("square_size", "squares", "id_bits", "placement_sigma", "landmarks")
LANDMARK_KEYS = ("id", "position", "yaw")


def read_landmarks(path) -> LandmarkMap:
    """Read landmarks.yaml (spec sections 2 and 3): ids unique and < 2**id_bits."""
    y = _Yaml(Path(path))
    d = y.mapping(y.data, (), LANDMARKS_KEYS, ("square_size", "squares", "id_bits", "landmarks"))
    lo, hi = PLAUSIBLE["square_size"]
    square = y.number(d["square_size"], ("square_size",), positive=True, lo=lo, hi=hi, unit="m")
    if not isinstance(d["squares"], list) or len(d["squares"]) != 2:
        raise y.error(("squares",), f"expected [columns, rows], got {_show(d['squares'])}")
    squares = tuple(y.integer(v, ("squares", i), minimum=2) for i, v in enumerate(d["squares"]))
    for i, v in enumerate(squares):
        if v > PLAUSIBLE["squares"]:
            raise y.error(("squares", i), f"{v} squares is outside the plausible range [2, {PLAUSIBLE['squares']}]")
    id_bits = y.integer(d["id_bits"], ("id_bits",), minimum=1)
    if id_bits > 52:
        raise y.error(("id_bits",), f"expected at most 52 bits, got {id_bits}")
    sigma = d.get("placement_sigma")
    lo, hi = PLAUSIBLE["placement_sigma"]
    sigma = None if sigma is None else y.number(sigma, ("placement_sigma",), positive=True, lo=lo, hi=hi, unit="m")
    items = d["landmarks"]
    if not isinstance(items, list) or not items:
        raise y.error(("landmarks",), f"expected a non-empty list of landmarks, got {_show(items)}")
    out, first = [], {}
    for i, item in enumerate(items):
        m = y.mapping(item, ("landmarks", i), LANDMARK_KEYS, ("id", "position"))
        lid = y.integer(m["id"], ("landmarks", i, "id"), minimum=0)
        if lid >= 2**id_bits:
            raise y.error(("landmarks", i, "id"), f"id {lid} does not fit in id_bits = {id_bits}")
        if lid in first:
            raise y.error(("landmarks", i, "id"), f"duplicate landmark id {lid} (also landmarks[{first[lid]}])")
        first[lid] = i
        pos = y.vector(m["position"], ("landmarks", i, "position"), 3, PLAUSIBLE["position"], "m")
        yaw = (y.number(m["yaw"], ("landmarks", i, "yaw"), lo=-2 * math.pi - _ANGLE_TOL, hi=2 * math.pi + _ANGLE_TOL,
                        unit="rad", why="yaw is in radians, not degrees") if "yaw" in m else 0.0)
        out.append(Landmark(id=lid, position=pos, yaw=yaw))
    return LandmarkMap(square_size=square, squares=squares, id_bits=id_bits, landmarks=tuple(out),
                       placement_sigma=sigma)


def write_landmarks(landmarks: LandmarkMap, path) -> Path:
    """Write landmarks.yaml atomically."""
    c, r = landmarks.squares
    text = (f"square_size: {_yfloat(landmarks.square_size)}        # metres\n"
            f"squares: [{int(c)}, {int(r)}]          # columns, rows of squares\n"
            f"id_bits: {int(landmarks.id_bits)}\n")
    if landmarks.placement_sigma is not None:
        text += f"placement_sigma: {_yfloat(landmarks.placement_sigma)}\n"
    text += "landmarks:\n"
    for lm in landmarks.landmarks:
        text += f"  - {{id: {int(lm.id)}, position: {_yvec(lm.position)}, yaw: {_yfloat(lm.yaw)}}}\n"
    return write_text(path, text)


# --------------------------------------------------------------------------- telemetry
def read_telemetry(path) -> Telemetry:
    """Read telemetry.csv (or dispatch a ``.tlog`` / ``.bin`` MAVLink log to
    ``fgloc.telemetry.read_log``).  CSV: header ``t,vn,ve,vd,roll,pitch,yaw``, optional
    ``heading`` and ``lat,lon,alt`` (all or none; lat, lon radians, alt metres), other columns
    ignored; at least 2 rows, ``t`` strictly increasing."""
    path = Path(path)
    if path.suffix.lower() in LOG_SUFFIXES:
        return _read_log(path)
    tab = _read_csv(path, TELEMETRY_COLUMNS)
    tab.min_rows(2, "telemetry rows")
    T, V, W = PLAUSIBLE["time"], PLAUSIBLE["speed"], PLAUSIBLE["rate"]
    t = tab.limit("t", tab.floats("t"), -T, T, "s")
    tab.increasing("t", t)
    v = np.stack([tab.limit(c, tab.floats(c), -V, V, "m/s") for c in ("vn", "ve", "vd")], axis=1)
    rpy = np.stack([tab.limit(c, tab.floats(c), -lim - _ANGLE_TOL, lim + _ANGLE_TOL, "rad", why)
                    for c, lim, why in (("roll", math.pi, "roll is in radians"),
                                        ("pitch", math.pi / 2, "pitch is in radians"),
                                        ("yaw", 2 * math.pi, "yaw is in radians"))], axis=1)
    heading = (tab.limit("heading", tab.floats("heading"), -2 * math.pi - _ANGLE_TOL, 2 * math.pi + _ANGLE_TOL,
                         "rad", "heading is in radians") if tab.has("heading") else None)
    lla = (np.stack([tab.floats(c) for c in LLA_COLUMNS], axis=1)
           if tab.require_group(LLA_COLUMNS, "position") else None)
    if lla is not None:
        tab.limit("alt", lla[:, 2], -PLAUSIBLE["altitude"], PLAUSIBLE["altitude"], "m")
    rates = (np.stack([tab.limit(c, tab.floats(c), -W, W, "rad/s") for c in RATE_COLUMNS], axis=1)
             if tab.require_group(RATE_COLUMNS, "body rate") else None)
    bad = _latlon_outside(lla)
    if bad is not None:
        name, i = bad
        raise _err(path, f"{name} = {float(lla[i, LLA_COLUMNS.index(name)])!r} is not in radians "
                   f"(|{name}| <= {LATLON_LIMITS[name]:.6g}); the flight format stores lat, lon in "
                   "radians, not degrees", tab.lines[i], name)
    return Telemetry(t=t, v_ned=v, rpy=rpy, heading=heading, lla=lla, source=str(path), rates_frd=rates)


def _latlon_outside(lla):
    """(column name, first row) of a lat / lon beyond :data:`LATLON_LIMITS`, or None."""
    if lla is None:
        return None
    for k, (name, limit) in enumerate(LATLON_LIMITS.items()):
        bad = np.flatnonzero(np.abs(np.asarray(lla, float)[:, k]) > limit)
        if len(bad):
            return name, int(bad[0])
    return None


def _read_log(path: Path) -> Telemetry:
    check_regular(path, MAX_LOG_BYTES, FlightFormatError)
    try:
        from fgloc.telemetry import read_log
    except ImportError as exc:
        raise _err(path, f"MAVLink log reading is unavailable ({exc}); convert the log to "
                   f"telemetry.csv ({','.join(TELEMETRY_COLUMNS)})") from None
    return read_log(path).telemetry


def write_telemetry(telemetry: Telemetry, path) -> Path:
    """Write telemetry.csv atomically (``heading`` and ``lat,lon,alt`` when present)."""
    _finite("telemetry", telemetry.t, telemetry.v_ned, telemetry.rpy, telemetry.heading, telemetry.lla)
    bad = _latlon_outside(telemetry.lla)
    if bad is not None:
        raise ValueError(f"telemetry.lla: {bad[0]} of row {bad[1]} is beyond {LATLON_LIMITS[bad[0]]:.6g}; "
                         "lat, lon must be radians (spec section 1)")
    header = list(TELEMETRY_COLUMNS)
    cols = [_floats_cells(telemetry.t)]
    cols += [_floats_cells(telemetry.v_ned[:, i]) for i in range(3)]
    cols += [_floats_cells(telemetry.rpy[:, i]) for i in range(3)]
    if telemetry.heading is not None:
        header.append("heading")
        cols.append(_floats_cells(telemetry.heading))
    if telemetry.lla is not None:
        header += list(LLA_COLUMNS)
        cols += [_floats_cells(telemetry.lla[:, i]) for i in range(3)]
    if telemetry.rates_frd is not None:
        _finite("telemetry rates", telemetry.rates_frd)
        header += list(RATE_COLUMNS)
        cols += [_floats_cells(telemetry.rates_frd[:, i]) for i in range(3)]
    return write_text(path, _csv_text(header, cols))


# --------------------------------------------------------------------------- frames.csv
def _read_frames(path: Path) -> tuple[Frames, list[int]]:
    tab = _read_csv(path, FRAMES_COLUMNS)
    frame = tab.ints("frame")
    t = tab.limit("t", tab.floats("t"), -PLAUSIBLE["time"], PLAUSIBLE["time"], "s")
    tab.increasing("t", t)
    files = tab.strings("file")
    seen_frame, seen_file = {}, {}
    for i, (f, name) in enumerate(zip(frame.tolist(), files)):
        parts = name.replace("\\", "/").split("/")
        if not name or name.startswith(("/", "\\")) or ".." in parts or ":" in parts[0]:
            raise _err(path, f"expected a file name inside images/, got {_show(name)}", tab.lines[i], "file")
        if f in seen_frame:
            raise _err(path, f"duplicate frame {f} (also line {seen_frame[f]})", tab.lines[i], "frame")
        if name in seen_file:
            raise _err(path, f"duplicate file {_show(name)} (also line {seen_file[name]})", tab.lines[i], "file")
        seen_frame[f], seen_file[name] = tab.lines[i], tab.lines[i]
    return Frames(frame=frame, t=t, file=tuple(files)), tab.lines


def read_frames(path) -> Frames:
    """Read frames.csv: ``frame,t,file``; frames and files unique, ``t`` strictly increasing."""
    return _read_frames(Path(path))[0]


def write_frames(frames: Frames, path) -> Path:
    """Write frames.csv atomically (file names CSV-quoted when they need it)."""
    _finite("frames", frames.t)
    for name in frames.file:
        if not name or name != name.strip() or "\n" in name or "\r" in name:
            raise ValueError(f"Frames.file: {name!r} cannot be written (empty, surrounding spaces or a newline)")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(FRAMES_COLUMNS)
    for f, t, name in zip(np.asarray(frames.frame).tolist(), np.asarray(frames.t, float).tolist(), frames.file):
        w.writerow([str(int(f)), repr(t), name])
    return write_text(path, buf.getvalue())


# --------------------------------------------------------------------------- detections.csv
def _corner_columns(tab: _Table) -> int:
    """Number of corners n given by complete columns u0,v0..u{n-1},v{n-1} (0 when none)."""
    idx = {}
    for name in tab.columns:
        m = _CORNER.fullmatch(name)
        if m:
            idx.setdefault(int(m.group(2)), set()).add(m.group(1))
    if not idx:
        return 0
    n = max(idx) + 1
    missing = [f"{a}{k}" for k in range(n) for a in "uv" if a not in idx.get(k, ())]
    if missing:
        raise _err(tab.path, f"corner columns come as complete pairs u0,v0..u{n - 1},v{n - 1}; missing "
                   f"{','.join(missing[:6])}{'...' if len(missing) > 6 else ''}", tab.header_line)
    return n


def _read_detections(path: Path) -> tuple[Detections, list[int]]:
    tab = _read_csv(path, DETECTIONS_COLUMNS)
    frame = tab.ints("frame")
    t = tab.limit("t", tab.floats("t"), -PLAUSIBLE["time"], PLAUSIBLE["time"], "s")
    tab.increasing("t", t, strict=False)
    lid = tab.ints("landmark_id", minimum=0)
    D = PLAUSIBLE["camera_distance"]
    p_C = np.stack([tab.floats(c) for c in ("x_c", "y_c", "z_c")], axis=1)
    bad = np.flatnonzero(p_C[:, 2] <= 0)
    if len(bad):
        raise _err(path, f"expected z_c > 0 (a landmark the camera sees lies in front of it), got "
                   f"{float(p_C[bad[0], 2])!r}", tab.lines[bad[0]], "z_c")
    for k, c in enumerate(("x_c", "y_c")):
        tab.limit(c, p_C[:, k], -D, D, "m")
    tab.limit("z_c", p_C[:, 2], PLAUSIBLE["min_depth"], D, "m")
    n_c = _corner_columns(tab)
    corners = None
    if n_c:
        P = PLAUSIBLE["pixel"]
        corners = np.stack([np.stack([tab.limit(f"u{k}", tab.floats(f"u{k}"), -P, P, "px"),
                                      tab.limit(f"v{k}", tab.floats(f"v{k}"), -P, P, "px")], axis=1)
                            for k in range(n_c)], axis=1)
    t_of, line_of = {}, {}      # an id may appear twice in one frame (spec v2): not an error here
    for i, (f, ti, k) in enumerate(zip(frame.tolist(), t.tolist(), lid.tolist())):
        if f in t_of and abs(ti - t_of[f]) > FRAME_TIME_TOL:
            raise _err(path, f"frame {f} has t = {ti!r} here but t = {t_of[f]!r} on line {line_of[f]}",
                       tab.lines[i], "t")
        t_of.setdefault(f, ti)
        line_of.setdefault(f, tab.lines[i])
    return Detections(frame=frame, t=t, landmark_id=lid, p_C=p_C, corners_px=corners), tab.lines


def read_detections(path) -> Detections:
    """Read detections.csv: ``frame,t,landmark_id,x_c,y_c,z_c`` plus optional corner columns
    ``u0,v0..u11,v11`` (complete pairs, all or none); ``t`` non-decreasing, one ``t`` per
    frame, one row per landmark per frame, ``z_c > 0``."""
    return _read_detections(Path(path))[0]


def write_detections(detections: Detections, path) -> Path:
    """Write detections.csv atomically (with the corner columns when ``corners_px`` is set)."""
    d = detections
    _finite("detections", d.t, d.p_C, d.corners_px)
    header = list(DETECTIONS_COLUMNS)
    cols = [_ints_cells(d.frame), _floats_cells(d.t), _ints_cells(d.landmark_id)]
    cols += [_floats_cells(np.asarray(d.p_C)[:, i]) for i in range(3)]
    if d.corners_px is not None:
        c = np.asarray(d.corners_px, float)
        for k in range(c.shape[1]):
            header += [f"u{k}", f"v{k}"]
            cols += [_floats_cells(c[:, k, 0]), _floats_cells(c[:, k, 1])]
    return write_text(path, _csv_text(header, cols))


# --------------------------------------------------------------------------- groundtruth.csv
def read_groundtruth(path) -> GroundTruth:
    """Read groundtruth.csv: ``t,x,y,z`` and optional ``qx,qy,qz,qw`` (unit to 1e-3);
    at least one row, ``t`` strictly increasing."""
    path = Path(path)
    tab = _read_csv(path, GROUNDTRUTH_COLUMNS)
    tab.min_rows(1)
    t = tab.limit("t", tab.floats("t"), -PLAUSIBLE["time"], PLAUSIBLE["time"], "s")
    tab.increasing("t", t)
    X = PLAUSIBLE["position"]
    p = np.stack([tab.limit(c, tab.floats(c), -X, X, "m") for c in ("x", "y", "z")], axis=1)
    q = None
    if tab.require_group(QUAT_COLUMNS, "orientation"):
        q = np.stack([tab.floats(c) for c in QUAT_COLUMNS], axis=1)
        _check_unit(path, q, tab.lines, QUAT_NORM_TOL)
    return GroundTruth(t=t, p_L=p, q_L_B=q)


def _check_unit(path, q, lines, tol):
    bad = np.flatnonzero(np.abs(np.linalg.norm(q, axis=1) - 1.0) > tol)
    if len(bad):
        i = int(bad[0])
        raise _err(path, f"quaternion norm {np.linalg.norm(q[i]):.6g}, expected a unit quaternion "
                   f"(to {tol:g})", lines[i])


def write_groundtruth(gt: GroundTruth, path) -> Path:
    """Write groundtruth.csv atomically (with ``qx,qy,qz,qw`` when ``q_L_B`` is set)."""
    _finite("groundtruth", gt.t, gt.p_L, gt.q_L_B)
    header = list(GROUNDTRUTH_COLUMNS)
    cols = [_floats_cells(gt.t)] + [_floats_cells(np.asarray(gt.p_L)[:, i]) for i in range(3)]
    if gt.q_L_B is not None:
        header += list(QUAT_COLUMNS)
        cols += [_floats_cells(np.asarray(gt.q_L_B)[:, i]) for i in range(4)]
    return write_text(path, _csv_text(header, cols))


# --------------------------------------------------------------------------- flight.yaml
META_KEYS = ("name", "notes", "files", "time_offset", "time_origin_unix")


def read_flight_meta(path) -> FlightMeta:
    """Read flight.yaml: optional ``name``, ``notes`` (strings), ``files`` (overrides of the
    names in :data:`DEFAULT_FILES`, relative to the folder), ``time_offset`` (s, camera time
    + offset = telemetry time); other keys are kept in ``extra``."""
    y = _Yaml(Path(path))
    d = y.mapping(y.data)
    name = y.string(d.get("name"), ("name",))
    notes = y.string(d.get("notes"), ("notes",))
    files = {}
    if d.get("files") is not None:
        fm = y.mapping(d["files"], ("files",), tuple(DEFAULT_FILES))
        for k, v in fm.items():
            files[k] = y.string(v, ("files", k), allow_none=False)
    T = PLAUSIBLE["time"]
    offset = (y.number(d["time_offset"], ("time_offset",), lo=-T, hi=T, unit="s")
              if d.get("time_offset") is not None else 0.0)
    origin = (y.number(d["time_origin_unix"], ("time_origin_unix",), lo=0.0, hi=T, unit="s")
              if d.get("time_origin_unix") is not None else None)
    extra = {k: v for k, v in d.items() if k not in META_KEYS}
    return FlightMeta(name=name, notes=notes, files=files, time_offset=offset, extra=extra,
                      time_origin_unix=origin)


def write_flight_meta(meta: FlightMeta, path) -> Path:
    """Write flight.yaml atomically."""
    d: dict[str, Any] = {}
    if meta.name is not None:
        d["name"] = meta.name
    if meta.notes is not None:
        d["notes"] = meta.notes
    if meta.files:
        unknown = sorted(set(meta.files) - set(DEFAULT_FILES))
        if unknown:
            raise ValueError(f"FlightMeta.files: unknown file key {unknown[0]!r}")
        d["files"] = dict(meta.files)
    d["time_offset"] = float(meta.time_offset)
    _finite("flight.yaml time_offset", [meta.time_offset])
    if meta.time_origin_unix is not None:
        _finite("flight.yaml time_origin_unix", [meta.time_origin_unix])
        d["time_origin_unix"] = float(meta.time_origin_unix)
    d.update({k: v for k, v in meta.extra.items() if k not in META_KEYS})
    return write_text(path, yaml.safe_dump(d, sort_keys=False, allow_unicode=True, default_flow_style=None))


def _meta_is_default(meta: FlightMeta) -> bool:
    return (meta.name is None and meta.notes is None and not meta.files and meta.time_offset == 0.0
            and not meta.extra and meta.time_origin_unix is None)


# --------------------------------------------------------------------------- the folder
def flight_paths(root, meta: FlightMeta | None = None) -> dict[str, Path]:
    """Paths of every flight file (defaults overridden by ``meta.files``)."""
    root = Path(root)
    names = dict(DEFAULT_FILES)
    if meta is not None:
        names.update(meta.files)
    return {k: root / v for k, v in names.items()}


def flight_inputs(root) -> dict[str, Path]:
    """{file key: path} of the files :func:`read_flight` reads from the folder ``root`` and that
    exist (``meta`` for flight.yaml; ``telemetry`` resolved to the CSV or the MAVLink log used;
    ``images`` the folder).  What :func:`fgloc.runs.input_fingerprint` hashes."""
    root = Path(root)
    meta_path = root / "flight.yaml"
    meta = read_flight_meta(meta_path) if meta_path.exists() else FlightMeta()
    paths = flight_paths(root, meta)
    if "telemetry" not in meta.files and not paths["telemetry"].exists():
        for name in TELEMETRY_LOGS:
            if (root / name).exists():
                paths["telemetry"] = root / name
                break
    found = {"meta": meta_path} if meta_path.exists() else {}
    found.update({k: p for k, p in paths.items() if p.exists()})
    return found


def read_flight(root) -> Flight:
    """Read and cross-check a whole flight folder (spec section 2).

    Beyond each file's own checks: telemetry from telemetry.csv, else telemetry.tlog /
    telemetry.bin; frames.csv is required when images/ exists, and every listed image must be
    there unless detections.csv is (the detector skips and counts frames whose image is
    missing or unreadable; the estimators then need only detections.csv); every
    detection's frame must be in frames.csv (when present) at the same time (to 1 ms);
    corner columns must match the board's inner-corner count.
    """
    root = Path(root)
    if not root.is_dir():
        raise _err(root, "not a flight folder (no such folder)" if not root.exists() else
                   "not a flight folder (not a folder)")
    meta_path = root / "flight.yaml"
    meta = read_flight_meta(meta_path) if meta_path.exists() else FlightMeta()
    paths = flight_paths(root, meta)
    for key in meta.files:                   # an override naming a missing file is an error
        if not paths[key].exists():
            raise _err(paths[key], f"not found (named by flight.yaml files.{key})")
    camera = read_camera(paths["camera"])
    landmarks = read_landmarks(paths["landmarks"])
    tel_path = paths["telemetry"]
    if "telemetry" not in meta.files and not tel_path.exists():
        for name in TELEMETRY_LOGS:
            if (root / name).exists():
                tel_path = root / name
                break
        else:
            raise _err(root, f"no telemetry: expected telemetry.csv, {' or '.join(TELEMETRY_LOGS)}")
    telemetry = read_telemetry(tel_path)

    frames = frame_lines = None
    images = paths["images"]
    if paths["frames"].exists():
        frames, frame_lines = _read_frames(paths["frames"])
    elif images.is_dir():
        raise _err(paths["frames"], f"file not found (required because {images} exists)")
    if frames is not None and images.is_dir() and not paths["detections"].exists():
        for name, line in zip(frames.file, frame_lines):
            if not (images / name).is_file():
                raise _err(paths["frames"], f"image {_show(name)} not found in {images}", line, "file")

    detections = None
    if paths["detections"].exists():
        detections, det_lines = _read_detections(paths["detections"])
        n_c = len(landmarks.corners_own())
        if detections.corners_px is not None and detections.corners_px.shape[1] != n_c:
            raise _err(paths["detections"], f"{detections.corners_px.shape[1]} corner column pairs, but the "
                       f"{landmarks.squares[0]}x{landmarks.squares[1]} board of {paths['landmarks'].name} "
                       f"has {n_c} inner corners (u0,v0..u{n_c - 1},v{n_c - 1})", 1)
        if detections.corners_px is not None and len(detections.frame):
            w, h = camera.image_size
            c = detections.corners_px
            outside = (c[..., 0] < -w) | (c[..., 0] > 2 * w) | (c[..., 1] < -h) | (c[..., 1] > 2 * h)
            if np.any(outside):
                i, k = (int(v[0]) for v in np.nonzero(outside))
                raise _err(paths["detections"], f"corner {k} at ({float(c[i, k, 0])!r}, {float(c[i, k, 1])!r}) px "
                           f"lies more than one image size outside the {w}x{h} image of {paths['camera'].name}",
                           det_lines[i], f"u{k}")
        if frames is not None:
            t_of = dict(zip(frames.frame.tolist(), frames.t.tolist()))
            for f, ti, line in zip(detections.frame.tolist(), detections.t.tolist(), det_lines):
                if f not in t_of:
                    raise _err(paths["detections"], f"frame {f} is not in {paths['frames'].name}", line, "frame")
                if abs(ti - t_of[f]) > FRAME_TIME_TOL:
                    raise _err(paths["detections"], f"t = {ti!r} but {paths['frames'].name} has frame {f} at "
                               f"t = {t_of[f]!r}", line, "t")
    _check_readout(camera, paths["camera"], frames, detections)
    groundtruth = read_groundtruth(paths["groundtruth"]) if paths["groundtruth"].exists() else None
    return Flight(root=root, camera=camera, landmarks=landmarks, telemetry=telemetry, frames=frames,
                  detections=detections, groundtruth=groundtruth, meta=meta)


def _check_readout(camera: Camera, path: Path, frames: Frames | None, detections: Detections | None) -> None:
    """A rolling-shutter readout cannot last longer than the shortest frame interval."""
    if not camera.readout_time:
        return
    t = frames.t if frames is not None else (np.unique(detections.t) if detections is not None else None)
    if t is None or len(t) < 2:
        return
    interval = float(np.min(np.diff(t)))
    if camera.readout_time > interval:
        raise _err(path, f"readout_time = {camera.readout_time!r} s is longer than the shortest frame interval "
                   f"({interval:.6g} s)", key="readout_time")


def check_estimable(flight: Flight) -> None:
    """Raise :class:`FlightFormatError` (one line) when a valid flight folder still cannot be
    estimated: detections.csv present but no camera frame inside the telemetry span (after
    ``time_offset``), or no frame inside it that sees a landmark of landmarks.yaml.  What
    ``fgloc check`` adds to :func:`read_flight`, so that a folder it passes is one every
    estimator starts on.  A folder with images but no detections.csv passes (the estimators
    detect first)."""
    det = flight.detections
    if det is None:
        return
    paths = flight_paths(flight.root, flight.meta)
    tel = flight.telemetry
    off = float(flight.meta.time_offset)
    if flight.frames is not None:
        t_frames = np.asarray(flight.frames.t, float)
    else:
        t_frames = np.unique(np.asarray(det.t, float))
    inside = (t_frames + off >= tel.t[0] - 1e-9) & (t_frames + off <= tel.t[-1] + 1e-9)
    if not np.any(inside):
        raise _err(paths["detections"], f"no camera frame lies inside the telemetry span [{tel.t[0]:.6g}, "
                   f"{tel.t[-1]:.6g}] s of {Path(tel.source).name} (time_offset {off:g} s): nothing to estimate")
    ids = np.fromiter(flight.landmarks.by_id(), int)
    seen = np.isin(np.asarray(det.landmark_id, int), ids)
    t_det = np.asarray(det.t, float) + off
    seen &= (t_det >= tel.t[0] - 1e-9) & (t_det <= tel.t[-1] + 1e-9)
    if not np.any(seen):
        raise _err(paths["detections"], f"no detection inside the telemetry span names a landmark of "
                   f"{paths['landmarks'].name}: nothing to estimate")


def write_flight(flight: Flight, root) -> Path:
    """Write every file of ``flight`` into the folder ``root`` (created), atomically per file.

    Images are not written (a Flight does not hold pixels).  Telemetry is always written as
    CSV; a ``files: telemetry`` override naming a MAVLink log is dropped from flight.yaml.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    meta = flight.meta
    if meta.files.get("telemetry", "").lower().endswith(LOG_SUFFIXES):
        meta = replace(meta, files={k: v for k, v in meta.files.items() if k != "telemetry"})
    paths = flight_paths(root, meta)
    if not _meta_is_default(meta):
        write_flight_meta(meta, root / "flight.yaml")
    write_camera(flight.camera, paths["camera"])
    write_landmarks(flight.landmarks, paths["landmarks"])
    write_telemetry(flight.telemetry, paths["telemetry"])
    if flight.frames is not None:
        write_frames(flight.frames, paths["frames"])
    if flight.detections is not None:
        write_detections(flight.detections, paths["detections"])
    if flight.groundtruth is not None:
        write_groundtruth(flight.groundtruth, paths["groundtruth"])
    return root


def describe_flight(flight: Flight) -> list[str]:
    """Human-readable lines saying what a flight folder holds (for ``fgloc check``)."""
    out = [f"flight {flight.meta.name or flight.root.name}: {flight.root}"]
    c = flight.camera
    out.append(f"  camera       {c.image_size[0]}x{c.image_size[1]} px, fx {c.K[0, 0]:.1f} fy {c.K[1, 1]:.1f}, "
               f"{len(c.dist)} {c.distortion_model} distortion coefficients"
               + ("" if c.pixel_sigma is None else f", pixel sigma {c.pixel_sigma:g} px")
               + (f", rolling shutter {c.readout_time * 1000:g} ms" if c.readout_time else ""))
    lm = flight.landmarks
    ids = sorted(lm.by_id())
    out.append(f"  landmarks    {len(ids)} (ids {ids[0]}..{ids[-1]}), {lm.squares[0]}x{lm.squares[1]} squares of "
               f"{lm.square_size * 1000:g} mm, {len(lm.corners_own())} inner corners")
    tel = flight.telemetry
    span = tel.t[-1] - tel.t[0]
    extra = [n for n, v in (("heading", tel.heading), ("lat/lon/alt", tel.lla), ("body rates", tel.rates_frd))
             if v is not None]
    out.append(f"  telemetry    {len(tel.t)} rows over {span:.2f} s ({(len(tel.t) - 1) / span:.2f} Hz) from "
               f"{Path(tel.source).name}" + (f", with {', '.join(extra)}" if extra else ""))
    if flight.frames is not None:
        fr = flight.frames
        if len(fr.t):
            out.append(f"  frames       {len(fr.t)} over [{fr.t[0]:.2f}, {fr.t[-1]:.2f}] s")
            outside = int(np.sum((fr.t + flight.meta.time_offset < tel.t[0]) |
                                 (fr.t + flight.meta.time_offset > tel.t[-1])))
            if outside:
                out.append(f"  warning      {outside} frames lie outside the telemetry span")
        else:
            out.append("  frames       0")
    if flight.detections is not None:
        d = flight.detections
        known = np.isin(d.landmark_id, ids)
        out.append(f"  detections   {len(d.frame)} rows in {len(np.unique(d.frame))} frames, "
                   f"{len(np.unique(d.landmark_id))} distinct landmarks"
                   + (", with corner pixels" if d.corners_px is not None else ", no corner pixels"))
        if not np.all(known):
            out.append(f"  warning      {int(np.sum(~known))} detections name ids not in landmarks.yaml: "
                       f"{sorted(set(d.landmark_id[~known].tolist()))[:10]}")
        repeated = len(repeated_id_rows(d))
        if repeated:
            out.append(f"  note         {repeated} detections repeat an id within their frame (allowed, spec v2: "
                       "possibly misread ids, counted by the estimators as repeated_id_detections)")
    if flight.groundtruth is not None:
        g = flight.groundtruth
        out.append(f"  groundtruth  {len(g.t)} rows" + (", with orientation" if g.q_L_B is not None else ""))
    if flight.meta.time_offset:
        out.append(f"  time offset  {flight.meta.time_offset:g} s")
    if flight.frames is None and flight.detections is None:
        out.append("  warning      neither frames.csv nor detections.csv: nothing to localise from")
    return out


# --------------------------------------------------------------------------- estimator outputs
def _json_safe(value):
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, Path):
        return str(value)
    return value


#: Public name of the JSON converter above (numpy -> Python, NaN/inf -> None, Path -> str), shared
#: by every JSON the project writes (fgloc.runs, fgloc.evaluation.table / report).
json_safe = _json_safe


def write_estimator_outputs(trajectory: Trajectory, out_dir, summary: dict | None = None) -> Path:
    """Write spec section 4's outputs into ``out_dir`` (created), each atomically.

    ``trajectory.tum`` (``t x y z qx qy qz qw``), ``trajectory.csv`` (the spec's columns, then
    ``sigma_roll,sigma_pitch,sigma_yaw,landmarks_in_view``; NaN sigmas as ``nan``) and
    ``summary.json``: the required keys from ``trajectory``, then ``trajectory.info``, then
    ``summary`` (later ones win); non-finite numbers become ``null``.  Returns ``out_dir``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tr = trajectory
    q = tr.quaternions if len(tr) else np.zeros((0, 4))
    rpy = tr.rpy if len(tr) else np.zeros((0, 3))
    sig = tr.position_sigma
    cols_tum = [_floats_cells(tr.t)] + [_floats_cells(tr.p_L[:, i]) for i in range(3)] + \
               [_floats_cells(q[:, i]) for i in range(4)]
    write_text(out / "trajectory.tum", "".join(" ".join(r) + "\n" for r in zip(*cols_tum)))
    cols = [_floats_cells(tr.t)] + [_floats_cells(tr.p_L[:, i]) for i in range(3)]
    cols += [_floats_cells(rpy[:, i]) for i in range(3)] + [_floats_cells(sig[:, i]) for i in range(3)]
    cols += [_floats_cells(np.asarray(tr.attitude_sigma, float)[:, i]) for i in range(3)]
    cols += [_ints_cells(tr.landmarks_in_view)]
    write_text(out / "trajectory.csv", _csv_text(TRAJECTORY_COLUMNS + TRAJECTORY_EXTRA_COLUMNS, cols))
    s = {"estimator": tr.estimator, "landmark_alignment_angle": tr.o_la,
         "landmark_alignment_sigma": tr.o_la_sigma, "frames": len(tr),
         "frames_with_landmarks": int(np.sum(tr.with_landmarks))}
    s.update(tr.info or {})
    s.update(summary or {})
    write_text(out / "summary.json", json.dumps(_json_safe(s), indent=2, allow_nan=False) + "\n")
    return out


def read_summary(path) -> dict:
    """Read an estimator's summary.json (a JSON object with the spec's required keys)."""
    path = Path(path)
    text = _read_text(path, MAX_JSON_BYTES)
    try:
        data = json.loads(text)
    except (ValueError, RecursionError) as exc:
        line = getattr(exc, "lineno", None)
        raise _err(path, f"not valid JSON ({getattr(exc, 'msg', type(exc).__name__)})", line) from None
    if not isinstance(data, dict):
        raise _err(path, f"expected a JSON object, got {type(data).__name__}")
    missing = [k for k in SUMMARY_KEYS if k not in data]
    if missing:
        raise _err(path, f"missing key(s) {', '.join(missing)}")
    return data


def read_trajectory_csv(path) -> Trajectory:
    """Read an estimator's trajectory.csv back into a :class:`Trajectory`.

    The full covariance is not stored: ``position_cov`` is diagonal from ``sigma_x..z``;
    ``R_L_B`` is rebuilt from the Z-Y-X Euler angles.  Missing ``sigma_roll..yaw`` give NaN,
    a missing ``landmarks_in_view`` gives zeros.  ``o_la``, its sigma, the estimator name and
    the rest of the summary (as ``info``) come from ``summary.json`` beside it when present
    (else NaN / ``"unknown"``).
    """
    path = Path(path)
    tab = _read_csv(path, TRAJECTORY_COLUMNS)
    t = tab.floats("t")
    tab.increasing("t", t)
    p = np.stack([tab.floats(c) for c in ("x", "y", "z")], axis=1)
    roll, pitch, yaw = (tab.floats(c) for c in ("roll", "pitch", "yaw"))
    sig = np.stack([tab.floats(c, allow_nan=True) for c in ("sigma_x", "sigma_y", "sigma_z")], axis=1)
    att = np.stack([tab.floats(c, allow_nan=True) if tab.has(c) else np.full(len(t), np.nan)
                    for c in ("sigma_roll", "sigma_pitch", "sigma_yaw")], axis=1)
    liv = tab.ints("landmarks_in_view", minimum=0) if tab.has("landmarks_in_view") else np.zeros(len(t), int)
    cov = np.zeros((len(t), 3, 3))
    idx = np.arange(3)
    cov[:, idx, idx] = sig**2
    summary_path = path.parent / "summary.json"
    info = read_summary(summary_path) if summary_path.exists() else {}

    def _num(key):
        v = info.get(key)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan

    estimator = info.get("estimator") if isinstance(info.get("estimator"), str) else "unknown"
    rest = {k: v for k, v in info.items() if k not in ("estimator", "landmark_alignment_angle",
                                                       "landmark_alignment_sigma")}
    return Trajectory(t=t, p_L=p, R_L_B=euler_zyx_to_matrix(roll, pitch, yaw).reshape(len(t), 3, 3),
                      position_cov=cov, attitude_sigma=att, o_la=_num("landmark_alignment_angle"),
                      o_la_sigma=_num("landmark_alignment_sigma"), landmarks_in_view=liv,
                      estimator=estimator, info=rest)


def read_tum(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a TUM trajectory ``t x y z qx qy qz qw`` (whitespace-separated, ``#`` comments).

    Returns ``t`` (n,), ``p`` (n, 3), ``q`` (n, 4) in TUM order as written (not
    renormalised; norms must be 1 to 1e-2); ``t`` non-decreasing (real third-party files,
    e.g. evo's EuRoC estimate, repeat time stamps).
    """
    path = Path(path)
    text = _read_text(path)
    rows, lines = [], []
    for n, line in _split_lines(text):
        cells = line.split()
        if len(cells) != 8:
            raise _err(path, f"expected 8 numbers 't x y z qx qy qz qw', got {len(cells)} fields", n)
        for c in cells:
            if not _NUMBER.fullmatch(c) or not math.isfinite(float(c)):
                raise _err(path, f"expected a finite number, got {_show(c)}", n)
        rows.append([float(c) for c in cells])
        lines.append(n)
    if not rows:
        raise _err(path, "no poses, expected lines 't x y z qx qy qz qw'")
    a = np.array(rows)
    d = np.diff(a[:, 0])
    if np.any(d < 0):
        i = int(np.flatnonzero(d < 0)[0]) + 1
        raise _err(path, f"t = {float(a[i, 0])!r} is before {float(a[i - 1, 0])!r} on line {lines[i - 1]}; "
                   f"expected non-decreasing times", lines[i])
    _check_unit(path, a[:, 4:8], lines, TUM_QUAT_NORM_TOL)
    return a[:, 0].copy(), a[:, 1:4].copy(), a[:, 4:8].copy()
