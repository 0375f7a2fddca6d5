"""camera.yaml to and from the calibration files other tools write.

- **ROS camera_info** — the ``camera_calibration`` / ``camera_info_manager`` YAML
  (``image_width``, ``camera_matrix: {rows, cols, data}``, ``distortion_model``,
  ``distortion_coefficients``, ...) and the CameraInfo message layout (``width``, ``height``,
  ``K``/``k`` (9), ``D``/``d``, ``distortion_model``; ROS 1 upper case, ROS 2 lower case).
  Without ``distortion_model`` the coefficient count decides (4, 5: plumb_bob; 8:
  rational_polynomial, OpenCV's 8-coefficient plumb_bob).  ROS ``equidistant`` is OpenCV's
  fisheye model.  ROS has no mounting; the export adds ``R_body_camera`` / ``t_body_camera``
  keys, which ROS's parsers ignore and this reader takes back.
- **OpenCV FileStorage** (YAML ``%YAML:1.0`` with ``!!opencv-matrix``, or XML) with the keys
  OpenCV's calibration samples write: ``image_width``, ``image_height``, ``camera_matrix``,
  ``distortion_coefficients`` (also ``Camera_Matrix`` / ``Distortion_Coefficients``, ``K``,
  ``D``) and ``fisheye_model`` (non-zero: equidistant); the export adds ``distortion_model``,
  ``R_body_camera``, ``t_body_camera``.  Read with ``cv2.FileStorage``.
- **Kalibr camchain** (``cam0: {camera_model: pinhole, intrinsics: [fu, fv, pu, pv],
  distortion_model: radtan | equidistant, distortion_coeffs, resolution, T_cam_imu,
  timeshift_cam_imu}``).  ``T_cam_imu`` maps IMU-frame points into the camera:
  ``p_C = T_cam_imu p_IMU``; the IMU frame is read as ROS's REP-103 body frame (x forward,
  y left, z up: the spec's body B, FLU), what Kalibr and ROS IMU drivers use, unless
  ``imu_frame="frd"`` (an autopilot's own FRD body, ``v_B = R_FRD_FLU^T (R_imu_cam v_C +
  t_imu_cam)``).  :func:`look_direction` says which way the result looks.  ``timeshift_cam_imu``
  (``t_imu = t_cam + shift``) is exactly flight.yaml's ``time_offset``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml

from fgloc.atomic import write_text
from fgloc.camera import check_lens
from fgloc.errors import FlightFormatError
from fgloc.flight.files import PLAUSIBLE
from fgloc.fileio import MAX_YAML_BYTES, read_head, read_text
from fgloc.flightdata import Camera
from fgloc.frames import R_BODY_CAMERA_THESIS, R_FRD_FLU
from fgloc.strict_yaml import YamlSyntaxError
from fgloc.strict_yaml import parse as parse_yaml

FORMATS = ("ros", "opencv", "kalibr")
_ROS_MODELS = {"plumb_bob": "plumb_bob", "rational_polynomial": "plumb_bob", "equidistant": "equidistant",
               "fisheye": "equidistant"}
_KALIBR_MODELS = {"radtan": "plumb_bob", "equidistant": "equidistant"}


@dataclass(frozen=True)
class CameraImport:
    """A camera read from another tool's file: ``camera``, the ``time_offset`` it implies
    (s, flight.yaml; Kalibr's timeshift_cam_imu) or None, whether the file carried a
    mounting, and notes for the user."""

    camera: Camera
    time_offset: float | None
    has_mounting: bool
    notes: tuple[str, ...] = ()


def _err(path, msg) -> FlightFormatError:
    return FlightFormatError(f"{path}: {msg}")


def _matrix(path, value, key, shape) -> np.ndarray:
    """A nested list, a flat list, or a ROS ``{rows, cols, data}`` mapping -> float array."""
    if isinstance(value, dict):
        if "data" not in value:
            raise _err(path, f"{key}: expected a mapping with rows, cols, data")
        rows, cols = value.get("rows"), value.get("cols")
        data = value["data"]
        if rows is not None or cols is not None:
            if not all(isinstance(v, int) and not isinstance(v, bool) and 0 < v <= 100 for v in (rows, cols)):
                raise _err(path, f"{key}: rows and cols must be small positive integers, got {rows!r} x {cols!r}")
            if not isinstance(data, list) or len(data) != rows * cols:
                got = len(data) if isinstance(data, list) else type(data).__name__
                raise _err(path, f"{key}: rows x cols = {rows} x {cols} does not match the {got} numbers of data")
            if shape is not None and len(shape) == 2 and (rows, cols) != tuple(shape):
                raise _err(path, f"{key}: expected a {shape[0]} x {shape[1]} matrix, got rows x cols = {rows} x {cols}")
        value = data
    try:
        a = np.asarray(value, float)
    except (TypeError, ValueError):
        raise _err(path, f"{key}: expected numbers, got {str(value)[:40]!r}") from None
    if shape is not None:
        n = int(np.prod(shape))
        if a.size != n:
            raise _err(path, f"{key}: expected {n} numbers {tuple(shape)}, got {a.size}")
        a = a.reshape(shape)
    else:
        a = a.ravel()
    if not np.all(np.isfinite(a)):
        raise _err(path, f"{key}: not all values are finite")
    return a


def _lens(path, dist, model) -> np.ndarray:
    try:
        return check_lens(dist, model)
    except ValueError as exc:
        raise _err(path, str(exc)) from None


def _camera(path, size, K, dist, model, R=None, t=None) -> Camera:
    dist = _lens(path, dist, model)
    if model == "plumb_bob" and len(dist) == 4:
        dist = np.append(dist, 0.0)
    for v, name in zip(size, ("width", "height")):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)) \
                or float(v) != round(float(v)) or not 0 < float(v) <= PLAUSIBLE["image_side"]:
            raise _err(path, f"image {name}: expected a whole number of pixels in [1, {PLAUSIBLE['image_side']}], "
                       f"got {str(v)[:40]!r}")
    w, h = (int(round(float(v))) for v in size)
    if w <= 0 or h <= 0:
        raise _err(path, f"image size: expected positive width and height, got {w} x {h}")
    if abs(K[2, 2] - 1.0) > 1e-12 or K[2, 0] != 0 or K[2, 1] != 0 or K[1, 0] != 0 or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise _err(path, f"camera matrix: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {K.tolist()}")
    R = R_BODY_CAMERA_THESIS.copy() if R is None else np.asarray(R, float)
    t = np.zeros(3) if t is None else np.asarray(t, float)
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise _err(path, "R_body_camera: expected a rotation matrix")
    return Camera(image_size=(w, h), K=np.asarray(K, float), dist=dist, R_body_camera=R, t_body_camera=t,
                  distortion_model=model)


def _load_yaml(path: Path) -> dict:
    text = read_text(path, MAX_YAML_BYTES, FlightFormatError)
    if text.lstrip().startswith("%YAML:1.0"):
        raise _err(path, "an OpenCV FileStorage file: read it with --format opencv")
    try:
        data, _ = parse_yaml(text)
    except YamlSyntaxError as exc:
        where = f": line {exc.line}" if exc.line else ""
        raise FlightFormatError(f"{path}{where}: not valid YAML ({exc.problem})") from None
    if not isinstance(data, dict):
        raise _err(path, "expected a YAML mapping")
    return data


def sniff_format(path) -> str:
    """``"opencv"``, ``"kalibr"`` or ``"ros"`` from a file's contents; FlightFormatError when
    it is none of them."""
    path = Path(path)
    head = read_head(path, 4096, FlightFormatError).decode("utf-8", "replace")
    if head.lstrip().startswith(("%YAML:1.0", "<?xml")) or "!!opencv-matrix" in head:
        return "opencv"
    data = _load_yaml(path)
    if any(isinstance(v, dict) and "intrinsics" in v for v in data.values()):
        return "kalibr"
    if {"camera_matrix", "K", "k"} & set(data):
        return "ros"
    raise _err(path, "not a ROS camera_info, OpenCV FileStorage or Kalibr camchain file "
                     "(no camera_matrix, K or cam0.intrinsics)")


# --------------------------------------------------------------------------- ROS
def read_ros(path) -> CameraImport:
    """A ROS camera_info YAML (either layout) -> :class:`CameraImport`."""
    path = Path(path)
    d = _load_yaml(path)
    if "camera_matrix" in d:
        size = (d.get("image_width"), d.get("image_height"))
        K = _matrix(path, d["camera_matrix"], "camera_matrix", (3, 3))
        dist = _matrix(path, d.get("distortion_coefficients", {"data": []}), "distortion_coefficients", None)
    else:
        kk = "K" if "K" in d else "k"
        dk = "D" if "D" in d else "d"
        size = (d.get("width"), d.get("height"))
        K = _matrix(path, d[kk], kk, (3, 3))
        dist = _matrix(path, d.get(dk, []), dk, None)
    if any(v is None for v in size):
        raise _err(path, "image_width / image_height (or width / height): missing")
    name = d.get("distortion_model")
    notes = []
    if name is None:
        if len(dist) not in (4, 5, 8):
            raise _err(path, f"no distortion_model and {len(dist)} coefficients: cannot tell the lens model")
        model = "plumb_bob"
        notes.append(f"no distortion_model: {len(dist)} coefficients read as OpenCV's plumb_bob")
    else:
        if str(name) not in _ROS_MODELS:
            raise _err(path, f"distortion_model: expected one of {', '.join(_ROS_MODELS)}, got {name!r}")
        model = _ROS_MODELS[str(name)]
    R = d.get("R_body_camera")
    t = d.get("t_body_camera")
    has = R is not None
    cam = _camera(path, size, K, dist, model,
                  None if R is None else _matrix(path, R, "R_body_camera", (3, 3)),
                  None if t is None else _matrix(path, t, "t_body_camera", (3,)))
    return CameraImport(cam, None, has, tuple(notes))


def ros_text(camera: Camera, name: str = "camera") -> str:
    """camera.yaml -> ROS ``camera_calibration`` YAML (plus the mounting keys)."""
    dist = np.asarray(camera.dist, float).ravel()
    if camera.distortion_model == "equidistant":
        model = "equidistant"
    elif len(dist) <= 5:
        model, dist = "plumb_bob", np.r_[dist, np.zeros(5)][:5]
    elif len(dist) == 8:
        model = "rational_polynomial"
    elif not np.any(dist[8:]):
        model, dist = "rational_polynomial", dist[:8]
    else:
        raise ValueError("ROS camera_info has no model for OpenCV's thin-prism / tilted coefficients")
    K = np.asarray(camera.K, float)
    P = np.c_[K, np.zeros(3)]
    d = {"image_width": int(camera.image_size[0]), "image_height": int(camera.image_size[1]), "camera_name": name,
         "camera_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in K.ravel()]},
         "distortion_model": model,
         "distortion_coefficients": {"rows": 1, "cols": len(dist), "data": [float(v) for v in dist]},
         "rectification_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in np.eye(3).ravel()]},
         "projection_matrix": {"rows": 3, "cols": 4, "data": [float(v) for v in P.ravel()]},
         "R_body_camera": [[float(v) for v in r] for r in np.asarray(camera.R_body_camera, float)],
         "t_body_camera": [float(v) for v in np.asarray(camera.t_body_camera, float)]}
    return yaml.safe_dump(d, sort_keys=False, default_flow_style=None)


# --------------------------------------------------------------------------- OpenCV
def _fs_node(fs, *names):
    for n in names:
        node = fs.getNode(n)
        if not node.empty():
            return n, node
    return None, None


def read_opencv(path) -> CameraImport:
    """An OpenCV FileStorage calibration (YAML or XML) -> :class:`CameraImport`."""
    import cv2

    path = Path(path)
    text = read_text(path, MAX_YAML_BYTES, FlightFormatError)      # bounded; no FIFO or device reaches OpenCV
    if "<!DOCTYPE" in text[:4096] or "<!ENTITY" in text:
        raise _err(path, "XML with a DOCTYPE or entities: not an OpenCV FileStorage file")
    try:
        return _read_opencv_text(path, text)
    except (cv2.error, SystemError) as exc:     # OpenCV's parser on malformed text (SystemError wraps its errors)
        cause = exc.__cause__ if isinstance(exc, SystemError) and exc.__cause__ is not None else exc
        msg = str(cause).strip().splitlines()[-1] if str(cause).strip() else type(cause).__name__
        raise _err(path, f"not a readable OpenCV FileStorage file ({msg[:100]})") from None


def _read_opencv_text(path: Path, text: str) -> CameraImport:
    import cv2

    fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    try:
        if not fs.isOpened():
            raise _err(path, "not a readable OpenCV FileStorage file")
        kname, knode = _fs_node(fs, "camera_matrix", "Camera_Matrix", "K", "cameraMatrix")
        dname, dnode = _fs_node(fs, "distortion_coefficients", "Distortion_Coefficients", "D", "dist", "distCoeffs")
        if knode is None:
            raise _err(path, "no camera matrix (camera_matrix, Camera_Matrix or K)")
        K = knode.mat()
        if K is None:
            raise _err(path, f"{kname}: expected an !!opencv-matrix")
        K = _matrix(path, K, kname, (3, 3))
        dist = np.zeros(5) if dnode is None else _matrix(path, dnode.mat(), dname, None)
        w, h = fs.getNode("image_width"), fs.getNode("image_height")
        if w.empty() or h.empty():
            raise _err(path, "image_width / image_height: missing")
        size = (w.real(), h.real())
        mnode = fs.getNode("distortion_model")
        fisheye = fs.getNode("fisheye_model")
        if not mnode.empty():
            model = mnode.string()
            if model not in ("plumb_bob", "equidistant"):
                raise _err(path, f"distortion_model: expected plumb_bob or equidistant, got {model!r}")
        elif not fisheye.empty() and int(fisheye.real()) != 0:
            model = "equidistant"
        else:
            model = "plumb_bob"
        R = fs.getNode("R_body_camera")
        t = fs.getNode("t_body_camera")
        has = not R.empty()
        cam = _camera(path, size, K, dist, model,
                      _matrix(path, R.mat(), "R_body_camera", (3, 3)) if has else None,
                      _matrix(path, t.mat(), "t_body_camera", (3,)) if not t.empty() else None)
    finally:
        fs.release()
    return CameraImport(cam, None, has)


def write_opencv(camera: Camera, path) -> Path:
    """camera.yaml -> OpenCV FileStorage (``.yaml`` / ``.yml`` or ``.xml``), atomically."""
    import cv2

    from fgloc.atomic import atomic_path

    path = Path(path)
    suffix = path.suffix.lower() if path.suffix.lower() in (".xml", ".yml", ".yaml", ".json") else ".yaml"
    with atomic_path(path) as tmp:
        real = tmp.with_suffix(suffix)           # FileStorage picks the format from the name
        fs = cv2.FileStorage(str(real), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", int(camera.image_size[0]))
        fs.write("image_height", int(camera.image_size[1]))
        fs.write("camera_matrix", np.asarray(camera.K, np.float64))
        fs.write("distortion_coefficients", np.asarray(camera.dist, np.float64).reshape(1, -1))
        fs.write("fisheye_model", int(camera.distortion_model == "equidistant"))
        fs.write("distortion_model", camera.distortion_model)
        fs.write("R_body_camera", np.asarray(camera.R_body_camera, np.float64))
        fs.write("t_body_camera", np.asarray(camera.t_body_camera, np.float64).reshape(3, 1))
        fs.release()
        real.replace(tmp)
    return path


# --------------------------------------------------------------------------- Kalibr
def _imu_to_body(imu_frame: str) -> np.ndarray:
    """R_B_IMU: IMU-frame vectors -> the spec's FLU body."""
    if imu_frame == "frd":
        return np.asarray(R_FRD_FLU, float).T
    if imu_frame == "flu":
        return np.eye(3)
    raise ValueError(f"imu_frame: expected 'frd' or 'flu', got {imu_frame!r}")


def read_kalibr(path, camera: str = "cam0", imu_frame: str = "flu") -> CameraImport:
    """A Kalibr camchain (pinhole-radtan or pinhole-equidistant) -> :class:`CameraImport`."""
    path = Path(path)
    d = _load_yaml(path)
    if camera not in d:
        cams = [k for k, v in d.items() if isinstance(v, dict)]
        raise _err(path, f"no camera {camera!r} (the file has {', '.join(cams) or 'none'})")
    c = d[camera]
    if not isinstance(c, dict):
        raise _err(path, f"{camera}: expected a mapping")
    where = f"{camera}."
    cm = c.get("camera_model", "pinhole")
    if cm != "pinhole":
        raise _err(path, f"{where}camera_model: only pinhole is supported, got {cm!r}")
    dm = c.get("distortion_model")
    if dm not in _KALIBR_MODELS:
        raise _err(path, f"{where}distortion_model: expected radtan or equidistant, got {dm!r}")
    fu, fv, pu, pv = _matrix(path, c.get("intrinsics"), where + "intrinsics", (4,))
    K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    dist = _matrix(path, c.get("distortion_coeffs"), where + "distortion_coeffs", (4,))
    if "resolution" not in c:
        raise _err(path, f"{where}resolution: missing")
    size = _matrix(path, c["resolution"], where + "resolution", (2,))
    R = t = None
    has = "T_cam_imu" in c
    if has:
        T = _matrix(path, c["T_cam_imu"], where + "T_cam_imu", (4, 4))
        if not np.allclose(T[3], [0, 0, 0, 1]):
            raise _err(path, f"{where}T_cam_imu: last row must be [0, 0, 0, 1]")
        T_imu_cam = np.linalg.inv(T)
        R_B_I = _imu_to_body(imu_frame)
        R, t = R_B_I @ T_imu_cam[:3, :3], R_B_I @ T_imu_cam[:3, 3]
    shift = c.get("timeshift_cam_imu")
    if shift is not None:
        try:
            shift = float(shift)
        except (TypeError, ValueError):
            raise _err(path, f"{where}timeshift_cam_imu: expected seconds, got {shift!r}") from None
    cam = _camera(path, size, K, dist, _KALIBR_MODELS[dm], R, t)
    notes = []
    if has:
        notes.append(f"mounting from {camera}.T_cam_imu (IMU frame read as {imu_frame.upper()})")
    return CameraImport(cam, shift, has, tuple(notes))


def kalibr_text(camera: Camera, time_offset: float = 0.0, imu_frame: str = "flu", name: str = "cam0") -> str:
    """camera.yaml -> a Kalibr camchain with one camera."""
    K = np.asarray(camera.K, float)
    if abs(K[0, 1]) > 0:
        raise ValueError("Kalibr's pinhole intrinsics [fu, fv, pu, pv] have no skew; K[0, 1] must be 0")
    dist = np.asarray(camera.dist, float).ravel()
    if camera.distortion_model == "equidistant":
        model = "equidistant"
    else:
        if np.any(dist[4:]):
            raise ValueError("Kalibr's radtan model has k1, k2, p1, p2 only; k3 and higher must be 0")
        model, dist = "radtan", dist[:4]
    R_B_I = _imu_to_body(imu_frame)
    T_imu_cam = np.eye(4)
    T_imu_cam[:3, :3] = R_B_I.T @ np.asarray(camera.R_body_camera, float)
    T_imu_cam[:3, 3] = R_B_I.T @ np.asarray(camera.t_body_camera, float)
    R_ci = T_imu_cam[:3, :3].T
    T = np.eye(4)
    T[:3, :3] = R_ci
    T[:3, 3] = -R_ci @ T_imu_cam[:3, 3]
    d = {name: {"camera_model": "pinhole", "intrinsics": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
                "distortion_model": model, "distortion_coeffs": [float(v) for v in dist],
                "resolution": [int(camera.image_size[0]), int(camera.image_size[1])],
                "T_cam_imu": [[float(v) for v in row] for row in T],
                "timeshift_cam_imu": float(time_offset)}}
    return yaml.safe_dump(d, sort_keys=False, default_flow_style=None)


def look_direction(camera: Camera) -> tuple[np.ndarray, float]:
    """The optical axis (camera z) in the body frame B (FLU, spec section 1) and its angle
    from straight down, degrees: (axis (3,), angle); a downward camera is near 0, one that
    looks up beyond 90."""
    axis = np.asarray(camera.R_body_camera, float)[:, 2]
    return axis, float(np.degrees(np.arccos(np.clip(-axis[2], -1.0, 1.0))))


# --------------------------------------------------------------------------- entry points
def import_camera(path, fmt: str | None = None, mounting: Camera | None = None, kalibr_camera: str = "cam0",
                  imu_frame: str = "flu") -> CameraImport:
    """Read another tool's calibration file (``fmt`` None: recognised from its contents).
    ``mounting``: a camera whose R_body_camera / t_body_camera replace the file's (or the
    thesis mounting, when the file has none)."""
    path = Path(path)
    if not path.is_file():
        raise _err(path, "file not found")
    fmt = fmt or sniff_format(path)
    if fmt == "ros":
        res = read_ros(path)
    elif fmt == "opencv":
        res = read_opencv(path)
    elif fmt == "kalibr":
        res = read_kalibr(path, kalibr_camera, imu_frame)
    else:
        raise ValueError(f"fmt: expected one of {FORMATS}, got {fmt!r}")
    notes = list(res.notes)
    if mounting is not None:
        res = replace(res, camera=replace(res.camera, R_body_camera=np.asarray(mounting.R_body_camera, float),
                                          t_body_camera=np.asarray(mounting.t_body_camera, float)), has_mounting=True)
        notes.append("mounting taken from --mounting")
    elif not res.has_mounting:
        notes.append("the file has no camera mounting: the thesis mounting (spec section 1) was written; "
                     "give --mounting camera.yaml for another")
    return replace(res, notes=tuple(notes))


def export_camera(camera: Camera, fmt: str, path, time_offset: float = 0.0, imu_frame: str = "flu") -> Path:
    """Write camera.yaml's content as ``fmt`` (ros, opencv, kalibr) to ``path``, atomically."""
    if fmt == "ros":
        return write_text(path, ros_text(camera))
    if fmt == "opencv":
        return write_opencv(camera, path)
    if fmt == "kalibr":
        return write_text(path, kalibr_text(camera, time_offset, imu_frame))
    raise ValueError(f"fmt: expected one of {FORMATS}, got {fmt!r}")
