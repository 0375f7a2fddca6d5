"""The flight folder as a whole (spec section 2): where its files are, reading and
cross-checking all of them into a :class:`~fgloc.flightdata.Flight`, whether it can be
estimated, and writing one."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from fgloc.flight.files import (DEFAULT_FILES, FRAME_TIME_TOL, LOG_SUFFIXES, _read_detections, _read_frames,
                                read_camera, read_flight_meta, read_groundtruth, read_landmarks, read_telemetry,
                                write_camera, write_detections, write_flight_meta, write_frames, write_groundtruth,
                                write_landmarks, write_telemetry)
from fgloc.flight.textio import _err, _show
from fgloc.flightdata import Camera, Detections, Flight, FlightMeta, Frames, LandmarkMap

#: MAVLink logs accepted in place of telemetry.csv, in order of preference.
TELEMETRY_LOGS = ("telemetry.tlog", "telemetry.bin")


def flight_paths(root, meta: FlightMeta | None = None) -> dict[str, Path]:
    """Paths of every flight file (defaults overridden by ``meta.files``), each one checked to
    lie inside the folder ``root`` after resolving links (:func:`inside_flight`): a flight
    folder never names a file elsewhere to be read or written over."""
    root = Path(root)
    names = dict(DEFAULT_FILES)
    if meta is not None:
        names.update(meta.files)
    paths = {k: root / v for k, v in names.items()}
    for k, p in paths.items():
        named = meta is not None and k in meta.files
        inside_flight(root, p, f"flight.yaml files.{k} = {_show(names[k])}" if named else None)
    return paths


def inside_flight(root, path, named_by: str | None = None) -> Path:
    """``path`` when it lies inside the flight folder ``root`` once every link is resolved
    (it need not exist); else :class:`FlightFormatError` naming it and, for a name from
    flight.yaml, the key (``named_by``)."""
    root, path = Path(root), Path(path)
    base = root.resolve()
    target = path.resolve()
    if target == base or base in target.parents:
        return path
    if named_by is not None:
        raise _err(root / "flight.yaml", f"{named_by} lies outside the flight folder {root} (resolved: {target}); "
                   "a flight's files must be inside its folder")
    raise _err(path, f"resolves to {target}, outside the flight folder {root}; a flight's files must be inside "
               "its folder (copy the file in instead of linking it)")


def flight_inputs(root) -> dict[str, Path]:
    """{file key: path} of the files :func:`read_flight` reads from the folder ``root`` and that
    exist (``meta`` for flight.yaml; ``telemetry`` resolved to the CSV or the MAVLink log used;
    ``images`` the folder).  What :func:`fgloc.runs.input_fingerprint` hashes."""
    root = Path(root)
    meta = flight_meta(root)
    meta_path = root / "flight.yaml"
    paths = flight_paths(root, meta)
    if "telemetry" not in meta.files and not paths["telemetry"].exists():
        for name in TELEMETRY_LOGS:
            if (root / name).exists():
                paths["telemetry"] = inside_flight(root, root / name)
                break
    found = {"meta": meta_path} if meta_path.exists() else {}
    found.update({k: p for k, p in paths.items() if p.exists()})
    return found


def flight_meta(root: Path) -> FlightMeta:
    """flight.yaml of the folder ``root`` (inside it), or the defaults when there is none."""
    meta_path = root / "flight.yaml"
    if not meta_path.exists() and not meta_path.is_symlink():
        return FlightMeta()
    return read_flight_meta(inside_flight(root, meta_path))


def read_flight(root, *, detections: bool = True) -> Flight:
    """Read and cross-check a whole flight folder (spec section 2).

    Beyond each file's own checks: telemetry from telemetry.csv, else telemetry.tlog /
    telemetry.bin; frames.csv is required when images/ exists, and every listed image must be
    there unless detections.csv is (the detector skips and counts frames whose image is
    missing or unreadable; the estimators then need only detections.csv); every
    detection's frame must be in frames.csv (when present) at the same time (to 1 ms);
    corner columns must match the board's inner-corner count.

    ``detections=False`` leaves detections.csv to the detector (``Flight.detections`` None,
    and an image missing from images/ is no error: the detector skips and counts it);
    :func:`read_detections_of` then reads it, or the detector hands back new ones
    (:func:`fgloc.vision.pipeline.flight_with_detections`).  Images are never read here.
    """
    root = Path(root)
    if not root.is_dir():
        raise _err(root, "not a flight folder (no such folder)" if not root.exists() else
                   "not a flight folder (not a folder)")
    meta = flight_meta(root)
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
                tel_path = inside_flight(root, root / name)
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
    if detections and frames is not None and images.is_dir() and not paths["detections"].exists():
        for name, line in zip(frames.file, frame_lines):
            if not (images / name).is_file():
                raise _err(paths["frames"], f"image {_show(name)} not found in {images}", line, "file")

    found = _read_checked_detections(paths, camera, landmarks, frames) if detections else None
    _check_readout(camera, paths["camera"], frames, found)
    groundtruth = read_groundtruth(paths["groundtruth"]) if paths["groundtruth"].exists() else None
    return Flight(root=root, camera=camera, landmarks=landmarks, telemetry=telemetry, frames=frames,
                  detections=found, groundtruth=groundtruth, meta=meta)


def read_detections_of(flight: Flight) -> Flight:
    """``flight`` with the detections of its detections.csv (None when there is none), read
    and cross-checked as :func:`read_flight` does: for a flight read with ``detections=False``."""
    paths = flight_paths(flight.root, flight.meta)
    found = _read_checked_detections(paths, flight.camera, flight.landmarks, flight.frames)
    _check_readout(flight.camera, paths["camera"], flight.frames, found)
    return replace(flight, detections=found)


def _read_checked_detections(paths: dict[str, Path], camera: Camera, landmarks: LandmarkMap,
                             frames: Frames | None) -> Detections | None:
    """detections.csv (None when absent), checked against the board, the image and frames.csv."""
    if not paths["detections"].exists():
        return None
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
    return detections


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


def _meta_is_default(meta: FlightMeta) -> bool:
    return (meta.name is None and meta.notes is None and not meta.files and meta.time_offset == 0.0
            and not meta.extra and meta.time_origin_unix is None)
