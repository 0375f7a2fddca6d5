"""One reader and one writer per file of the flight folder (spec section 2): camera.yaml,
landmarks.yaml, telemetry.csv (or a MAVLink log, read by :mod:`fgloc.telemetry`), frames.csv,
detections.csv, groundtruth.csv and flight.yaml, with the format's columns, tolerances and
physical plausibility bounds."""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fgloc.atomic import atomic_path
from fgloc.camera import check_lens
from fgloc.errors import FlightFormatError
from fgloc.fileio import MAX_LOG_BYTES, check_regular
from fgloc.flight.csvio import _check_unit, _csv_text, _finite, _floats_cells, _ints_cells, _read_csv, _Table
from fgloc.flight.textio import _CORNER, _err, _show
from fgloc.flight.yamlio import _Yaml, _yfloat, _ymat, _yvec
from fgloc.flightdata import Camera, Detections, FlightMeta, Frames, GroundTruth, Landmark, LandmarkMap, Telemetry
from fgloc.telemetry import read_log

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

#: Suffixes of the MAVLink logs (telemetry.tlog, DataFlash .bin) read by :mod:`fgloc.telemetry`.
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

#: OpenCV distortion vector lengths accepted in camera.yaml (4 is padded with k3 = 0).
DIST_LENGTHS = (4, 5, 8, 12, 14)
#: Format tolerances (properties of the file format, not tuning knobs).
ROTATION_TOL = 1e-5         # max |R^T R - I| and |det R - 1| for camera.yaml R_body_camera
QUAT_NORM_TOL = 1e-3        # max | |q| - 1 | for groundtruth.csv quaternions
FRAME_TIME_TOL = 1e-3       # s, detections.csv t vs frames.csv t of the same frame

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
    "mounting_sigma": 1.0,     # rad, camera.yaml mounting_sigma (v3)
    "height": 1e5,             # m, |height| of landmarks.yaml origin_lla (v3)
}
_ANGLE_TOL = 1e-6              # rad, slack on the angle ranges below (rounding in logs)


# --------------------------------------------------------------------------- writing
def _write_checked(path, text: str, reader) -> Path:
    """Write ``text`` to ``path`` atomically, but only once ``reader`` -- the reader that will
    read the file -- accepts it: a command never leaves a file fgloc itself then rejects (a
    negative placement_sigma, a board of 1e9 m squares, an image width of 1e23).  Raises the
    reader's :class:`FlightFormatError`, naming ``path``; nothing is written then."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8", errors="surrogateescape")
        try:
            reader(tmp)
        except FlightFormatError as exc:
            msg = str(exc).replace(str(tmp), str(path))
            raise FlightFormatError(f"{msg} (not written: fgloc would refuse to read this file)") from None
    return path


# --------------------------------------------------------------------------- camera.yaml
CAMERA_KEYS = ("image_size", "K", "dist", "R_body_camera", "t_body_camera", "pixel_sigma",
               "distortion_model", "readout_time", "exposure_time", "mounting_sigma", "intrinsics_sigma")
INTRINSICS_SIGMA_KEYS = ("K", "dist")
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
    try:
        check_lens(dist, model)                 # what the projection supports (e.g. no tilted sensor)
    except ValueError as exc:
        raise y.error(("dist",), str(exc).removeprefix("dist: ")) from None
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
    mounting = (None if d.get("mounting_sigma") is None else
                y.number(d["mounting_sigma"], ("mounting_sigma",), positive=True, hi=PLAUSIBLE["mounting_sigma"],
                         unit="rad", why="mounting_sigma is in radians"))
    lens_sigma = None
    if d.get("intrinsics_sigma") is not None:
        m = y.mapping(d["intrinsics_sigma"], ("intrinsics_sigma",), INTRINSICS_SIGMA_KEYS, INTRINSICS_SIGMA_KEYS)
        s_K = y.vector(m["K"], ("intrinsics_sigma", "K"), 4, PLAUSIBLE["image_side"], "px")
        s_d = y.vector(m["dist"], ("intrinsics_sigma", "dist"), sorted({len(d["dist"]), len(dist)}),
                       PLAUSIBLE["distortion"])
        for key, v in (("K", s_K), ("dist", s_d)):
            if (v < 0).any():
                raise y.error(("intrinsics_sigma", key), f"expected 1-sigmas >= 0, got {_show(m[key])}")
        lens_sigma = np.r_[s_K, s_d, np.zeros(len(dist) - len(s_d))]    # k3 padded with dist: held, sigma 0
    return Camera(image_size=size, K=K, dist=dist, R_body_camera=R, t_body_camera=t, pixel_sigma=sigma,
                  distortion_model=model, readout_time=readout, exposure_time=exposure, mounting_sigma=mounting,
                  intrinsics_sigma=lens_sigma)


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
    if getattr(camera, "mounting_sigma", None) is not None:
        text += f"mounting_sigma: {_yfloat(camera.mounting_sigma)}\n"
    if camera.intrinsics_sigma is not None:
        s = np.ravel(np.asarray(camera.intrinsics_sigma, float))
        n = len(np.ravel(camera.dist))
        if len(s) != 4 + n or not np.all(np.isfinite(s)) or (s < 0).any():
            raise ValueError(f"Camera.intrinsics_sigma: expected {4 + n} finite 1-sigmas >= 0 (fx, fy, cx, cy, "
                             f"then one per dist coefficient), got {s.tolist()}")
        text += (f"intrinsics_sigma:                 # 1 sigma of the lens (spec v3)\n"
                 f"  K: {_yvec(s[:4])}         # fx, fy, cx, cy in pixels\n"
                 f"  dist: {_yvec(s[4:])}\n")
    return _write_checked(path, text, read_camera)


# --------------------------------------------------------------------------- landmarks.yaml
LANDMARKS_KEYS = ("square_size", "squares", "id_bits", "placement_sigma", "origin_lla", "o_la", "landmarks")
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
    origin = None
    if d.get("origin_lla") is not None:              # v3: degrees, degrees, metres
        origin = y.vector(d["origin_lla"], ("origin_lla",), 3)
        for i, (name, lim, unit) in enumerate((("lat", 90.0, "deg"), ("lon", 180.0, "deg"),
                                               ("height", PLAUSIBLE["height"], "m"))):
            y.number(origin[i], ("origin_lla", i), lo=-lim, hi=lim, unit=unit,
                     why="origin_lla is lat, lon in degrees and height in metres" if i < 2 else "")
    o_la = (None if d.get("o_la") is None else
            y.number(d["o_la"], ("o_la",), lo=-2 * math.pi - _ANGLE_TOL, hi=2 * math.pi + _ANGLE_TOL, unit="rad",
                     why="o_la is in radians, not degrees"))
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
                       placement_sigma=sigma, origin_lla=origin, o_la=o_la)


def write_landmarks(landmarks: LandmarkMap, path) -> Path:
    """Write landmarks.yaml atomically."""
    c, r = landmarks.squares
    text = (f"square_size: {_yfloat(landmarks.square_size)}        # metres\n"
            f"squares: [{int(c)}, {int(r)}]          # columns, rows of squares\n"
            f"id_bits: {int(landmarks.id_bits)}\n")
    if landmarks.placement_sigma is not None:
        text += f"placement_sigma: {_yfloat(landmarks.placement_sigma)}\n"
    if getattr(landmarks, "origin_lla", None) is not None:
        text += f"origin_lla: {_yvec(landmarks.origin_lla)}   # lat, lon degrees, height m (WGS-84)\n"
    if getattr(landmarks, "o_la", None) is not None:
        text += f"o_la: {_yfloat(landmarks.o_la)}   # rad, surveyed\n"
    text += "landmarks:\n"
    for lm in landmarks.landmarks:
        text += f"  - {{id: {int(lm.id)}, position: {_yvec(lm.position)}, yaw: {_yfloat(lm.yaw)}}}\n"
    return _write_checked(path, text, read_landmarks)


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
    return _write_checked(path, _csv_text(header, cols), read_telemetry)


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
    return _write_checked(path, buf.getvalue(), read_frames)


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
    return _write_checked(path, _csv_text(header, cols), read_detections)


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


def write_groundtruth(gt: GroundTruth, path) -> Path:
    """Write groundtruth.csv atomically (with ``qx,qy,qz,qw`` when ``q_L_B`` is set)."""
    _finite("groundtruth", gt.t, gt.p_L, gt.q_L_B)
    header = list(GROUNDTRUTH_COLUMNS)
    cols = [_floats_cells(gt.t)] + [_floats_cells(np.asarray(gt.p_L)[:, i]) for i in range(3)]
    if gt.q_L_B is not None:
        header += list(QUAT_COLUMNS)
        cols += [_floats_cells(np.asarray(gt.q_L_B)[:, i]) for i in range(4)]
    return _write_checked(path, _csv_text(header, cols), read_groundtruth)


# --------------------------------------------------------------------------- flight.yaml
META_KEYS = ("name", "notes", "files", "time_offset", "time_origin_unix")


def read_flight_meta(path) -> FlightMeta:
    """Read flight.yaml: optional ``name``, ``notes`` (strings), ``files`` (overrides of the
    names in :data:`DEFAULT_FILES`, relative to the folder), ``time_offset`` (s, camera time
    + offset = telemetry time), ``time_origin_unix``; any other key is an error (spec section
    2: unknown keys are an error, as everywhere -- ``time_ofset: 0.3`` is a typo, not a note)."""
    y = _Yaml(Path(path))
    d = y.mapping(y.data, (), META_KEYS)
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
    return FlightMeta(name=name, notes=notes, files=files, time_offset=offset, time_origin_unix=origin)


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
    if meta.extra:
        raise ValueError(f"FlightMeta.extra: flight.yaml has no key {sorted(meta.extra)[0]!r} (spec section 2)")
    return _write_checked(path, yaml.safe_dump(d, sort_keys=False, allow_unicode=True, default_flow_style=None), read_flight_meta)
