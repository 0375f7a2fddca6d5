"""A flight's camera frames -> detections.csv.

``images/`` (listed in frames.csv) are spread over a process pool, each frame through
:class:`fgloc.vision.detector.Detector`, with a tqdm progress bar; the rows are written to
detections.csv (``fgloc.flight.write_detections``, with the 24 corner columns).

Cache: ``.detections.cache.json`` beside detections.csv records, per image file, its size
and modification time (nanoseconds) and what the detector found in it, under a key of
everything else the result depends on (camera.yaml, landmarks.yaml, the detector settings,
this module's cache version).  A rerun detects only new or changed images; while nothing
changed, :func:`ensure_detections` reuses detections.csv as it is.

A detections.csv that this cache does not describe
(no cache file, or a detections.csv whose SHA-256 differs from the one recorded — e.g. the
simulator's direct detections, or a file the user edited) was provided by someone else, and
:func:`ensure_detections` keeps it; ``fgloc detect`` always (re)writes it.

Bad input: a frame whose file is missing, zero bytes, truncated, undecodable or of a size
other than camera.yaml's is skipped with a warning and counted; when no frame is usable,
one :class:`~fgloc.errors.VisionError`.
"""
from __future__ import annotations

import concurrent.futures as cf
from concurrent.futures.process import BrokenProcessPool   # imported: cf.process exists only once a pool ran
import dataclasses
import hashlib
import json
import logging
import multiprocessing
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fgloc.atomic import write_text
from fgloc.config import config_path, from_mapping, load_section
from fgloc.errors import ConfigError, FglocError, VisionError
from fgloc.fileio import MAX_IMAGE_BYTES, MAX_YAML_BYTES, read_limited
from fgloc.flight.files import read_camera, read_frames, read_landmarks, write_detections
from fgloc.flight.folder import flight_meta, flight_paths, read_detections_of
from fgloc.flightdata import Camera, Detections, Flight, Frames, LandmarkMap
from fgloc.vision.detector import REJECT_REASONS, Detector, DetectorConfig
from fgloc.workers import die_with_parent

log = logging.getLogger(__name__)

CACHE_NAME = ".detections.cache.json"
CACHE_VERSION = 1
#: Why a frame is skipped, in report order.
SKIP_REASONS = ("missing", "zero_bytes", "truncated", "unreadable", "wrong_size")


@dataclass(frozen=True)
class PipelineConfig:
    """``configs/detector.yaml``, section ``pipeline``.

    workers : detection processes, 0 = one per CPU core; chunksize : frames per task.
    """

    workers: int = 0
    chunksize: int = 2

    def __post_init__(self):
        if self.workers < 0:
            raise ConfigError(f"pipeline.workers: expected 0 (one per core) or more, got {self.workers}")
        if self.chunksize < 1:
            raise ConfigError(f"pipeline.chunksize: expected 1 or more, got {self.chunksize}")


def load_detector_config(path=None) -> tuple[DetectorConfig, PipelineConfig]:
    """(DetectorConfig, PipelineConfig) from ``path`` (default: the bundled detector.yaml)."""
    p = config_path(path or "detector")
    return load_section(DetectorConfig, p, "detector"), load_section(PipelineConfig, p, "pipeline")


@dataclass(frozen=True)
class DetectReport:
    """What :func:`detect_flight` did.

    detections_csv : the file written; frames : frames in frames.csv; used : frames
    detected (fresh + reused); reused : frames taken from the cache; skipped : frames not
    usable, per reason; detections : rows written; rejected : candidate boards rejected,
    per reason; unknown_ids : boards with an id not in landmarks.yaml, count per id;
    seconds : wall time; workers : processes used.
    """

    detections_csv: Path
    frames: int
    used: int
    reused: int
    skipped: dict[str, int]
    detections: int
    rejected: dict[str, int]
    unknown_ids: dict[int, int]
    seconds: float
    workers: int
    frames_with_landmarks: int = 0
    warnings: tuple[str, ...] = field(default_factory=tuple)
    detected: Detections | None = None    # the rows written to detections_csv, as data

    def summary_lines(self) -> list[str]:
        fresh = self.used - self.reused
        fps = fresh / self.seconds if self.seconds > 0 and fresh else 0.0
        lines = [f"detections: {self.detections} landmark rows in {self.frames_with_landmarks} of "
                 f"{self.frames} frames -> {self.detections_csv}",
                 f"frames: {self.used} used ({self.reused} from the cache, {fresh} detected"
                 + (f" at {fps:.1f} frames/s on {self.workers} worker(s)" if fresh else "") + ")"]
        skipped = {k: v for k, v in self.skipped.items() if v}
        if skipped:
            lines.append("skipped frames: " + ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in skipped.items()))
        rejected = {k: v for k, v in self.rejected.items() if v}
        if rejected:
            lines.append("rejected boards: " + ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in rejected.items()))
        if self.unknown_ids:
            lines.append("ids not in landmarks.yaml (not used): " + ", ".join(
                f"id {k} x{v}" for k, v in sorted(self.unknown_ids.items())))
        return lines

    def one_line(self) -> str:
        """The report in one line: frames used / skipped (per reason), detections, unknown ids."""
        skipped = {k: v for k, v in self.skipped.items() if v}
        why = " (" + ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in skipped.items()) + ")" if skipped else ""
        unknown = ", ".join(f"{k} x{v}" for k, v in sorted(self.unknown_ids.items())) or "none"
        return (f"detection: {self.used} of {self.frames} frames used ({self.reused} from the cache), "
                f"{sum(skipped.values())} skipped{why}; {self.detections} detections in "
                f"{self.frames_with_landmarks} frames; unknown ids: {unknown}; {self.seconds:.1f} s "
                f"-> {self.detections_csv}")


# --------------------------------------------------------------------------- images
def read_image(path) -> np.ndarray:
    """Read one camera frame as (H, W) uint8 grayscale.

    Raises VisionError with ``.reason`` one of 'missing', 'zero_bytes', 'truncated',
    'unreadable' (the message names the file).  PNGs must end with their IEND chunk and
    JPEGs must reach their EOI marker (:func:`_jpeg_complete`), so a truncated file is never
    half-decoded.
    """
    import cv2

    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise _skip("missing", f"{path}: image file not found")
    try:                                    # a regular file only: a FIFO or device is refused at once
        data = read_limited(path, MAX_IMAGE_BYTES, VisionError)
    except VisionError as exc:
        raise _skip("missing" if "file not found" in str(exc) else "unreadable", str(exc)) from None
    if not data:
        raise _skip("zero_bytes", f"{path}: image file is empty (0 bytes)")
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        if b"IEND" not in data[-12:]:
            raise _skip("truncated", f"{path}: truncated PNG (no IEND chunk at the end)")
    elif data[:2] == b"\xff\xd8":
        if not _jpeg_complete(data):
            raise _skip("truncated", f"{path}: truncated JPEG (no end-of-image marker)")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None or img.size == 0:
        raise _skip("unreadable", f"{path}: not a readable image (png or jpg expected)")
    return img


def check_images(flight, progress: bool = False) -> int:
    """Decode every image frames.csv lists and compare its size with camera.yaml.

    ``flight``: a :class:`~fgloc.flightdata.Flight` as read.  An image missing from images/
    is passed over (the reader decided whether that is allowed).  Returns how many images
    were decoded; VisionError naming the first file that cannot be decoded (truncated,
    unreadable) or whose size is not camera.yaml's ``image_size``.
    """
    from tqdm import tqdm

    if flight.frames is None:
        return 0
    images = flight_paths(flight.root, flight.meta)["images"]
    if not images.is_dir():
        return 0
    want = tuple(int(v) for v in flight.camera.image_size)
    n = 0
    for name in tqdm(flight.frames.file, desc="check images", unit="image", disable=None if progress else True):
        p = images / name
        if not p.exists():
            continue
        img = read_image(p)
        h, w = img.shape[:2]
        if (w, h) != want:
            raise VisionError(f"{p}: image is {w}x{h} pixels, camera.yaml says {want[0]}x{want[1]}")
        n += 1
    return n


def _jpeg_complete(data: bytes) -> bool:
    """Whether a JPEG's marker stream reaches the main image's end-of-image marker.

    Walks the segments from SOI (their lengths skip APPn payloads such as an EXIF
    thumbnail) and each scan's entropy-coded data (where 0xFF is followed by 0x00, a
    restart marker or more 0xFF fill); bytes after the EOI (e.g. the raw Bayer data a
    Raspberry Pi camera appends) are allowed.
    """
    n, pos = len(data), 2
    while pos + 2 <= n:
        if data[pos] != 0xFF:
            return False
        marker = data[pos + 1]
        if marker == 0xFF:                                # fill byte before a marker
            pos += 1
        elif marker == 0xD9:                              # EOI
            return True
        elif marker == 0x01 or 0xD0 <= marker <= 0xD7:    # TEM, RSTn: no length
            pos += 2
        else:
            if pos + 4 > n:
                return False
            pos += 2 + int.from_bytes(data[pos + 2:pos + 4], "big")
            if marker == 0xDA:                            # SOS: skip the entropy-coded data
                while True:
                    pos = data.find(b"\xff", pos)
                    if pos < 0 or pos + 1 >= n:
                        return False
                    nxt = data[pos + 1]
                    if nxt == 0x00 or 0xD0 <= nxt <= 0xD7:
                        pos += 2
                    elif nxt == 0xFF:
                        pos += 1
                    else:
                        break
    return False


def _skip(reason: str, message: str) -> VisionError:
    err = VisionError(message)
    err.reason = reason
    return err


# --------------------------------------------------------------------------- worker
_WORKER: dict = {}


def _init_worker(camera, landmarks, config, parent_pid: int | None = None) -> None:
    import cv2

    if parent_pid is not None:              # a kill -9 of the detecting process leaves no worker behind
        die_with_parent(parent_pid)
    cv2.setNumThreads(1)                    # one frame per process; no oversubscription
    _WORKER["detector"] = Detector(camera, landmarks, config)


def _detect_file(path: str) -> dict:
    """Detect one image file -> a JSON-able record (the cache entry minus the file key)."""
    import cv2

    det = _WORKER["detector"]
    try:
        img = read_image(path)
        res = det.detect(img)
    except VisionError as exc:
        reason = getattr(exc, "reason", "wrong_size")
        return {"status": reason, "message": str(exc) if reason != "wrong_size" else f"{path}: {exc}"}
    except cv2.error as exc:                # an image OpenCV chokes on: skipped, not a traceback
        return {"status": "unreadable", "message": f"{path}: OpenCV cannot process it ({str(exc).strip()[-120:]})"}
    rows = [[int(b.landmark_id), *map(float, b.p_C), *map(float, b.corners_px.ravel())] for b in res.boards]
    return {"status": "ok", "rows": rows, "rejected": {k: int(v) for k, v in res.rejected.items() if v},
            "unknown": [int(b.landmark_id) for b in res.unknown]}


# --------------------------------------------------------------------------- cache
def _sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(read_limited(path, MAX_IMAGE_BYTES)).hexdigest()
    except OSError:
        return None


def _setup_key(paths: dict, config: DetectorConfig) -> str:
    h = hashlib.sha256()
    h.update(f"fgloc-detect-cache-v{CACHE_VERSION}\n".encode())
    for name in ("camera", "landmarks"):
        h.update(read_limited(paths[name], MAX_YAML_BYTES, VisionError))
    h.update(json.dumps(dataclasses.asdict(config), sort_keys=True).encode())
    return h.hexdigest()


def _file_key(path: Path) -> list | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return [int(st.st_size), int(st.st_mtime_ns)]


def _load_cache(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return {}
    if not isinstance(data, dict) or data.get("version") != CACHE_VERSION or not isinstance(data.get("images"), dict):
        return {}
    return data


# --------------------------------------------------------------------------- the flight
def _flight_paths(root: Path) -> dict:
    return flight_paths(root, flight_meta(root))


@dataclass(frozen=True)
class _Inputs:
    """What detection reads of a flight: its paths, camera, landmarks and frames."""

    paths: dict
    camera: Camera
    landmarks: LandmarkMap
    frames: Frames


def _inputs(flight) -> _Inputs:
    """From a :class:`~fgloc.flightdata.Flight` as read (nothing read again), or from the path
    of a flight folder (camera.yaml, landmarks.yaml, frames.csv read here: no telemetry needed)."""
    if isinstance(flight, Flight):
        paths = flight_paths(flight.root, flight.meta)
        images = paths["images"]
        if not images.is_dir():
            raise VisionError(f"{images}: no images folder to detect landmarks in")
        if flight.frames is None:
            raise VisionError(f"{paths['frames']}: file not found (required because {images} exists)")
        return _Inputs(paths, flight.camera, flight.landmarks, flight.frames)
    root = Path(flight)
    if not root.is_dir():
        raise VisionError(f"{root}: not a flight folder (no such folder)")
    paths = _flight_paths(root)
    images = paths["images"]
    if not images.is_dir():
        raise VisionError(f"{images}: no images folder to detect landmarks in")
    if not paths["frames"].exists():
        raise VisionError(f"{paths['frames']}: file not found (required because {images} exists)")
    return _Inputs(paths, read_camera(paths["camera"]), read_landmarks(paths["landmarks"]),
                   read_frames(paths["frames"]))


def detect_flight(flight, config: DetectorConfig | None = None, workers: int | None = None,
                  progress: bool = True, force: bool = False, out=None,
                  pipeline: PipelineConfig | None = None) -> DetectReport:
    """Detect the landmarks in every frame of a flight and write detections.csv.

    Parameters
    ----------
    flight : a :class:`~fgloc.flightdata.Flight` (``fgloc.flight.read_flight``; its camera,
        landmarks and frames are used as read), or the path of a flight folder (camera.yaml,
        landmarks.yaml, frames.csv, images/; read here).
    config : DetectorConfig; default from configs/detector.yaml.
    workers : processes (None: the config's ``workers``; 0: one per CPU core; 1: in-process).
    progress : show a tqdm bar on stderr.
    force : ignore the cache and detect every frame again.
    out : detections.csv path (default: the flight's detections.csv).
    pipeline : PipelineConfig; default from configs/detector.yaml.

    Returns the :class:`DetectReport`; its ``detected`` holds the rows written, as data.
    Raises VisionError when there is no images/ folder or no frame is usable.
    """
    from tqdm import tqdm

    t0 = time.perf_counter()
    if not isinstance(flight, Flight) and not Path(flight).is_dir():
        raise VisionError(f"{flight}: not a flight folder (no such folder)")
    if config is None or pipeline is None:
        d_cfg, p_cfg = load_detector_config()
        config = config or d_cfg
        pipeline = pipeline or p_cfg
    inputs = _inputs(flight)
    paths, camera, landmarks, frames = inputs.paths, inputs.camera, inputs.landmarks, inputs.frames
    images = paths["images"]
    Detector(camera, landmarks, config)                 # validates the design up front
    out = Path(out) if out is not None else paths["detections"]
    cache_path = out.parent / CACHE_NAME
    setup = _setup_key(paths, config)
    cache = {} if force else _load_cache(cache_path)
    cached = cache.get("images", {}) if cache.get("setup") == setup else {}

    n = len(frames.frame)
    if n == 0:
        raise VisionError(f"{paths['frames']}: lists no frames")
    records: list[dict | None] = [None] * n
    keys: list[list | None] = [None] * n
    todo = []
    for i, name in enumerate(frames.file):
        p = images / name
        keys[i] = _file_key(p)
        if keys[i] is None:
            records[i] = {"status": "missing", "message": f"{p}: image file not found (listed in "
                                                            f"{paths['frames'].name})"}
            continue
        entry = cached.get(name)
        if entry is not None and entry.get("key") == keys[i]:
            records[i] = dict(entry, reused=True)
        else:
            todo.append(i)

    n_workers = pipeline.workers if workers is None else workers
    if n_workers < 0:
        raise VisionError(f"workers: expected 0 (one per core) or more, got {n_workers}")
    if n_workers == 0:
        n_workers = os.cpu_count() or 1
    n_workers = max(1, min(n_workers, len(todo))) if todo else 1
    bar = tqdm(total=len(todo), desc="detect", unit="frame", disable=None if progress else True)
    try:
        todo_paths = [str(images / frames.file[i]) for i in todo]
        if n_workers == 1:
            _init_worker(camera, landmarks, config)
            results = map(_detect_file, todo_paths)
            executor = None
        else:
            # fresh interpreters: forking a parent whose OpenCV / BLAS thread pools are live
            # can deadlock the children
            method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
            ctx = multiprocessing.get_context(method)
            executor = cf.ProcessPoolExecutor(n_workers, mp_context=ctx, initializer=_init_worker,
                                              initargs=(camera, landmarks, config, os.getpid()))
            results = executor.map(_detect_file, todo_paths, chunksize=max(1, pipeline.chunksize))
        try:
            for i, rec in zip(todo, results):
                records[i] = rec
                bar.update(1)
        except BrokenProcessPool:
            # e.g. a script without the ``if __name__ == "__main__":`` guard that the
            # forkserver / spawn start methods need: finish in this process instead
            log.warning("the detection process pool failed; detecting the remaining frames in this process")
            _init_worker(camera, landmarks, config)
            for i in todo:
                if records[i] is None:
                    records[i] = _detect_file(str(images / frames.file[i]))
                    bar.update(1)
        finally:
            if executor is not None:
                executor.shutdown(cancel_futures=True)
    finally:
        bar.close()

    skipped = dict.fromkeys(SKIP_REASONS, 0)
    rejected = dict.fromkeys(REJECT_REASONS, 0)
    unknown: dict[int, int] = {}
    warnings = []
    rows_f, rows_t, rows = [], [], []
    used = reused = with_lm = 0
    for i, rec in enumerate(records):
        status = rec["status"]
        if status != "ok":
            skipped[status] = skipped.get(status, 0) + 1
            warnings.append(rec["message"])
            log.warning("skipping frame %d: %s", int(frames.frame[i]), rec["message"])
            continue
        used += 1
        reused += bool(rec.get("reused"))
        for k, v in rec.get("rejected", {}).items():
            rejected[k] = rejected.get(k, 0) + int(v)
        for lid in rec.get("unknown", []):
            unknown[int(lid)] = unknown.get(int(lid), 0) + 1
        frame_rows = sorted(rec["rows"], key=lambda r: r[0])
        with_lm += bool(frame_rows)
        for r in frame_rows:
            rows_f.append(int(frames.frame[i]))
            rows_t.append(float(frames.t[i]))
            rows.append(r)
    for lid, count in sorted(unknown.items()):
        log.warning("landmark id %d seen %d time(s) but not in %s: not used", lid, count, paths["landmarks"].name)
    if used == 0:
        detail = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in skipped.items() if v)
        raise VisionError(f"{images}: no usable image among the {n} frames of {paths['frames'].name} ({detail})")

    arr = np.asarray(rows, float).reshape(len(rows), -1) if rows else np.zeros((0, 28))
    dets = Detections(frame=np.asarray(rows_f, np.int64), t=np.asarray(rows_t, float),
                      landmark_id=arr[:, 0].astype(np.int64), p_C=np.ascontiguousarray(arr[:, 1:4]),
                      corners_px=np.ascontiguousarray(arr[:, 4:]).reshape(len(arr), (arr.shape[1] - 4) // 2, 2))
    write_detections(dets, out)
    if with_lm == 0:
        log.warning("no landmark found in any of the %d usable frames", used)
    entries = {}
    for i, rec in enumerate(records):
        if rec["status"] == "missing" or keys[i] is None:
            continue
        e = {k: v for k, v in rec.items() if k != "reused"}
        e["key"] = keys[i]
        entries[frames.file[i]] = e
    write_text(cache_path, json.dumps({"version": CACHE_VERSION, "setup": setup,
                                       "detector_config": dataclasses.asdict(config),
                                       "detections_sha256": _sha256(out), "images": entries}))
    return DetectReport(out, n, used, reused, skipped, len(rows), rejected, unknown,
                        time.perf_counter() - t0, n_workers if len(todo) else 0, with_lm, tuple(warnings), dets)


def _recorded_config(cache: dict) -> DetectorConfig:
    """The detector settings that wrote a cached detections.csv (``fgloc detect --config``
    may have used other settings than the bundled ones); the bundled ones if unrecorded."""
    recorded = cache.get("detector_config")
    if isinstance(recorded, dict):
        try:
            return from_mapping(DetectorConfig, recorded, "detector cache")
        except FglocError:
            pass
    return load_detector_config()[0]


def detections_are_current(flight) -> bool | None:
    """Whether a flight's detections.csv is the cached result of its current images.

    ``flight``: a :class:`~fgloc.flightdata.Flight` (its frames as read) or the path of a
    flight folder.  None: detections.csv was not written by :func:`detect_flight` (no cache
    describes it); True: every image and the setup are unchanged; False: something changed
    (stale).
    """
    paths = flight_paths(flight.root, flight.meta) if isinstance(flight, Flight) else _flight_paths(Path(flight))
    det = paths["detections"]
    cache = _load_cache(det.parent / CACHE_NAME)
    if not det.exists() or not cache or cache.get("detections_sha256") != _sha256(det):
        return None
    try:
        if cache.get("setup") != _setup_key(paths, _recorded_config(cache)):
            return False
        frames = flight.frames if isinstance(flight, Flight) else read_frames(paths["frames"])
    except (OSError, FglocError):
        return False
    if frames is None:
        return False
    entries = cache["images"]
    for name in frames.file:
        key = _file_key(paths["images"] / name)
        entry = entries.get(name)
        if key is None:
            if entry is not None:
                return False
            continue
        if entry is None or entry.get("key") != key:
            return False
    return True


def _detect_if_needed(flight, progress: bool, workers: int | None, on_report) -> DetectReport | None:
    """Detection when the flight has images/ and detections.csv is absent or stale (module
    notes); None when there is nothing to do."""
    paths = flight_paths(flight.root, flight.meta) if isinstance(flight, Flight) else _flight_paths(Path(flight))
    if not paths["images"].is_dir():
        return None
    det = paths["detections"]
    if det.exists():
        state = detections_are_current(flight)
        if state is None:
            log.info("%s: using the existing detections.csv (not written by fgloc detect)", det)
            return None
        if state:
            return None
        log.warning("%s: images or settings changed since detection; detecting again", det)
    # detect again with the settings that made the existing detections, not the defaults
    cache = _load_cache(det.parent / CACHE_NAME)
    config = _recorded_config(cache) if cache else None
    report = detect_flight(flight, config=config, progress=progress, workers=workers)
    for line in report.summary_lines():
        log.warning(line) if "skipped" in line else log.info(line)
    if on_report is not None:
        on_report(report)
    return report


def ensure_detections(root, progress: bool = True, workers: int | None = None,
                      on_report=None) -> Path | None:
    """Make sure a flight folder with images/ has current detections; run detection if needed.

    Returns None when the flight has no images/ folder (nothing to do), else the path of
    detections.csv: reused when it is current (or was provided by someone else, see the
    module notes), (re)written by :func:`detect_flight` when absent or stale.
    ``on_report``: called with the :class:`DetectReport` when detection ran (the CLIs print
    its :meth:`DetectReport.one_line`).  :func:`flight_with_detections` does the same for a
    flight already read.
    """
    root = Path(root)
    paths = _flight_paths(root)
    if not paths["images"].is_dir():
        return None
    report = _detect_if_needed(root, progress, workers, on_report)
    return report.detections_csv if report is not None else paths["detections"]


def flight_with_detections(flight: Flight, progress: bool = True, workers: int | None = None,
                           on_report=None) -> Flight:
    """``flight`` (read by ``fgloc.flight.read_flight(root, detections=False)``) with its
    detections: those of detections.csv when it is current or was provided by someone else
    (read and cross-checked, :func:`fgloc.flight.read_detections_of`), else the ones detected
    now in its images (:func:`detect_flight`, which also writes detections.csv and the cache).
    Camera, landmarks and frames are the flight's as read; only the images are read here.
    ``on_report`` as for :func:`ensure_detections`.
    """
    report = _detect_if_needed(flight, progress, workers, on_report)
    if report is None:
        return read_detections_of(flight)
    return dataclasses.replace(flight, detections=report.detected)
