"""Capture times of camera frames: from images and videos to frames.csv (spec section 2).

Where a frame's time comes from:

- ``exif`` — the camera's own clock: EXIF ``DateTimeOriginal`` + ``SubSecTimeOriginal``
  (+ ``OffsetTimeOriginal``, the time zone), read with Pillow.
- ``trigger`` — the autopilot's clock: the camera trigger / feedback messages of its log
  (DataFlash ``CAM`` / ``TRIG``, MAVLink ``CAMERA_FEEDBACK`` / ``CAMERA_TRIGGER``), matched to
  the images in order; dropped trigger messages and missed images are found from the gaps.
- ``pts`` — a timestamps file as libcamera-vid / raspivid ``--save-pts`` write it (Matroska
  "timecode format v2": one time in milliseconds per line), for videos and image sequences.
- a video's own per-frame timestamps (``cv2.VideoCapture``, ``CAP_PROP_POS_MSEC``).

Times land on the camera clock of spec v2: ``t = 0`` at the first frame for camera-clock
sources (with ``time_origin_unix`` when the Unix time of that instant is known), the
autopilot's clock itself for triggers (``time_offset = 0``, ``time_origin_unix`` from the
log's GPS or SYSTEM_TIME clock).
"""
from __future__ import annotations

import calendar
import re
import shutil
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from fgloc.atomic import atomic_folder, atomic_path
from fgloc.errors import FglocError, VisionError
from fgloc.fileio import MAX_TABLE_BYTES, read_text

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
VIDEO_SUFFIXES = (".mp4", ".h264", ".264", ".mkv", ".avi", ".mov", ".mjpeg")
RAW_STREAM_SUFFIXES = (".h264", ".264", ".mjpeg")     #: elementary streams: no container, no timestamps
TIME_SOURCES = ("exif", "trigger", "pts", "video")

_EXIF_IFD = 0x8769
_DATETIME_ORIGINAL = 36867
_SUBSEC_ORIGINAL = 37521
_OFFSET_ORIGINAL = 36881
_EXIF_FORMAT = re.compile(r"\s*(\d{4}):(\d{2}):(\d{2})[ T](\d{2}):(\d{2}):(\d{2})\s*")
_OFFSET_FORMAT = re.compile(r"\s*([+-])(\d{2}):?(\d{2})\s*")


@dataclass(frozen=True)
class CaptureTimes:
    """Frame times of a set of images, in frame order.

    sources : (n,) the source files (or video frame names), in frame order.
    t : (n,) seconds on the camera clock, strictly increasing.
    time_origin_unix : Unix time (UTC s) of ``t = 0`` or None.
    time_offset : camera -> telemetry clock offset (s, flight.yaml) or None when not known.
    notes : lines for the user (what was decided, what was dropped).
    """

    sources: tuple
    t: np.ndarray
    time_origin_unix: float | None = None
    time_offset: float | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)


# --------------------------------------------------------------------------- listing
def _natural_key(path: Path):
    return [int(s) if s.isdigit() else s.lower() for s in re.split(r"(\d+)", path.name)]


def list_images(folder) -> list[Path]:
    """The png / jpg images of ``folder`` (not recursive), in natural name order
    (``img2`` before ``img10``).  Raises VisionError when there are none."""
    folder = Path(folder)
    if not folder.is_dir():
        raise VisionError(f"{folder}: not a folder of images")
    paths = sorted((p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES),
                   key=_natural_key)
    if not paths:
        raise VisionError(f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
    return paths


# --------------------------------------------------------------------------- EXIF
@dataclass(frozen=True)
class ExifTime:
    """One image's EXIF capture time: ``seconds`` the wall-clock time read as if it were UTC
    (calendar seconds since 1970, sub-seconds included); ``utc_offset`` (s) the time zone
    from OffsetTimeOriginal, or None; ``subsec`` whether SubSecTimeOriginal was there."""

    seconds: float
    utc_offset: float | None
    subsec: bool

    def unix(self, utc_offset: float | None = None) -> float | None:
        off = self.utc_offset if self.utc_offset is not None else utc_offset
        return None if off is None else self.seconds - off


def _text(value) -> str | None:
    if value is None:
        return None
    if isinstance(value, bytes):
        value = value.decode("ascii", "replace")
    return str(value).strip("\x00 ").strip() or None


def parse_utc_offset(text) -> float:
    """``"+03:00"`` / ``"-0530"`` -> seconds east of UTC; ValueError otherwise."""
    m = _OFFSET_FORMAT.fullmatch(str(text))
    if not m:
        raise ValueError(f"expected a UTC offset like +03:00, got {text!r}")
    sign = 1.0 if m.group(1) == "+" else -1.0
    hours, minutes = int(m.group(2)), int(m.group(3))
    if hours > 14 or minutes > 59:
        raise ValueError(f"expected a UTC offset like +03:00, got {text!r}")
    return sign * (3600.0 * hours + 60.0 * minutes)


def exif_time(path) -> ExifTime | None:
    """The EXIF capture time of one image, or None when it has none (no EXIF block, no
    DateTimeOriginal, or one that is not a date).  Raises VisionError when the file is not
    an image."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        with Image.open(path) as im:
            exif = im.getexif()
            sub = exif.get_ifd(_EXIF_IFD)
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise VisionError(f"{path}: cannot be read as an image ({exc})") from None
    stamp = _text(sub.get(_DATETIME_ORIGINAL))
    if stamp is None:
        return None
    m = _EXIF_FORMAT.fullmatch(stamp)
    if not m:
        return None
    y, mo, d, h, mi, s = (int(g) for g in m.groups())
    try:
        seconds = float(calendar.timegm((y, mo, d, h, mi, s, 0, 0, 0)))
    except (ValueError, OverflowError):
        return None
    if not (1 <= mo <= 12 and 1 <= d <= 31 and h < 24 and mi < 60 and s < 61):
        return None
    frac = _text(sub.get(_SUBSEC_ORIGINAL))
    has_sub = frac is not None and frac.isdigit()
    if has_sub:
        seconds += int(frac) / 10.0 ** len(frac)
    off_text = _text(sub.get(_OFFSET_ORIGINAL))
    try:
        offset = parse_utc_offset(off_text) if off_text else None
    except ValueError:
        offset = None
    return ExifTime(seconds, offset, has_sub)


def exif_capture_times(paths, utc_offset: float | None = None, progress: bool = False) -> CaptureTimes:
    """Capture times of images from their EXIF, ordered by time.

    ``utc_offset`` (s east of UTC) is the camera clock's time zone for images without
    OffsetTimeOriginal; without either, the times stay relative (no ``time_origin_unix``).
    Raises VisionError listing the images without an EXIF capture time, and naming two
    images with the same capture time.
    """
    from tqdm import tqdm

    paths = [Path(p) for p in paths]
    times, missing = [], []
    for p in tqdm(paths, desc="EXIF", unit="image", disable=None if progress else True):
        et = exif_time(p)
        (missing.append(p.name) if et is None else times.append((p, et)))
    if missing:
        shown = ", ".join(missing[:8]) + (f" and {len(missing) - 8} more" if len(missing) > 8 else "")
        raise VisionError(f"{paths[0].parent}: {len(missing)} of {len(paths)} images have no EXIF capture time "
                          f"(DateTimeOriginal): {shown}")
    order = sorted(range(len(times)), key=lambda k: (times[k][1].seconds, _natural_key(times[k][0])))
    times = [times[k] for k in order]
    sec = np.array([et.seconds for _, et in times])
    same = np.flatnonzero(np.diff(sec) <= 0)
    if len(same):
        a, b = times[same[0]][0].name, times[same[0] + 1][0].name
        whole = "" if times[same[0]][1].subsec else " (EXIF has whole seconds only)"
        raise VisionError(f"{paths[0].parent}: {a} and {b} have the same EXIF capture time{whole}; "
                          "use --times trigger or --times pts FILE")
    offsets = {et.utc_offset for _, et in times if et.utc_offset is not None}
    notes = []
    if len(offsets) > 1:
        notes.append(f"EXIF time zones differ between images ({sorted(offsets)} s): each image read in its own")
    unix = [et.unix(utc_offset) for _, et in times]
    origin = None
    if all(u is not None for u in unix):
        unix = np.array(unix)
        if np.any(np.diff(unix) <= 0):
            raise VisionError(f"{paths[0].parent}: EXIF times go backwards once their time zones are applied")
        origin = float(unix[0])
        t = unix - origin
    else:
        t = sec - sec[0]
        notes.append("EXIF times carry no time zone (OffsetTimeOriginal) and none was given (--utc-offset): "
                     "frame times are relative, flight.yaml gets no time_origin_unix")
    if not all(et.subsec for _, et in times):
        notes.append("some images have no SubSecTimeOriginal: their times are whole seconds")
    return CaptureTimes(tuple(p for p, _ in times), t, origin, None, tuple(notes))


# --------------------------------------------------------------------------- pts files
def read_pts(path) -> np.ndarray:
    """Frame times (n,) in seconds from a timestamps file (libcamera-vid / raspivid
    ``--save-pts``: optional ``# timecode format v2`` header, one time in milliseconds per
    line).  Raises VisionError naming the file and line of anything else, or times that do
    not increase."""
    path = Path(path)
    lines = read_text(path, MAX_TABLE_BYTES, VisionError).splitlines()
    t, where = [], []
    for i, line in enumerate(lines, 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        try:
            v = float(s)
        except ValueError:
            raise VisionError(f"{path}:{i}: expected a time in milliseconds, got {s[:40]!r}") from None
        if not np.isfinite(v):
            raise VisionError(f"{path}:{i}: time is not finite ({s})")
        if t and v <= t[-1]:
            raise VisionError(f"{path}:{i}: time {s} ms does not increase (line {where[-1]}: {t[-1]:g} ms)")
        t.append(v)
        where.append(i)
    if not t:
        raise VisionError(f"{path}: no timestamps in the file")
    return np.asarray(t) / 1000.0


def write_pts(t, path) -> Path:
    """Write frame times (s) as a ``timecode format v2`` file (milliseconds), atomically."""
    from fgloc.atomic import write_text
    return write_text(path, "# timecode format v2\n" + "".join(f"{1000.0 * v:.3f}\n" for v in np.asarray(t, float)))


def pts_capture_times(sources, pts_path) -> CaptureTimes:
    """Frames (in order) timed by a pts file; counts must agree."""
    t = read_pts(pts_path)
    if len(t) != len(sources):
        raise VisionError(f"{pts_path}: {len(t)} timestamps for {len(sources)} frames; they must be as many")
    return CaptureTimes(tuple(sources), t - t[0], None, None,
                        (f"times from {Path(pts_path).name}; the camera clock's Unix time is unknown",))


# --------------------------------------------------------------------------- triggers
@dataclass(frozen=True)
class TriggerMatch:
    """Images matched to trigger times.

    t : (n_images,) time of each image (s, the trigger's clock); interpolated : (n_images,)
    bool, images whose trigger is missing from the log (time interpolated between the
    neighbouring triggers); unmatched_triggers : indices of triggers with no image (the
    camera missed them).
    """

    t: np.ndarray
    interpolated: np.ndarray
    unmatched_triggers: np.ndarray


def match_triggers(trigger_t, n_images: int, image_t=None, names=None) -> TriggerMatch:
    """Match ``n_images`` images, in order, to the camera triggers ``trigger_t`` (m,).

    Equal counts match one to one.  More images than triggers: the log dropped trigger
    messages, found as gaps of k intervals (k - 1 missing triggers); when the gaps account
    for every extra image, those images get times interpolated on the trigger grid.  Fewer
    images than triggers, or extra images the gaps cannot place, need image times
    (``image_t``, e.g. EXIF, any offset): each image goes to the trigger nearest to its time
    under the one offset that matches the most images; if two different matchings fit as
    well, the match is ambiguous.  Raises VisionError when no unique match exists.
    """
    g = np.asarray(trigger_t, float)
    m, n = len(g), int(n_images)
    if m < 2:
        raise VisionError(f"the log has {m} camera trigger(s) for {n} images: cannot match")
    if np.any(np.diff(g) <= 0):
        raise VisionError("camera trigger times do not increase")
    dt = float(np.median(np.diff(g)))
    if image_t is None:
        if n == m:
            return TriggerMatch(g.copy(), np.zeros(n, bool), np.zeros(0, int))
        slots = np.rint(np.diff(g) / dt).astype(int) - 1              # missing triggers in each gap
        missing = int(np.clip(slots, 0, None).sum())
        if n > m and missing == n - m:
            t, interp = [g[0]], [False]
            for k in range(m - 1):
                for s in range(1, slots[k] + 1):
                    t.append(g[k] + (g[k + 1] - g[k]) * s / (slots[k] + 1))
                    interp.append(True)
                t.append(g[k + 1])
                interp.append(False)
            return TriggerMatch(np.asarray(t), np.asarray(interp), np.zeros(0, int))
        if n > m:
            raise VisionError(f"{n} images but {m} camera triggers, and the gaps between triggers account for "
                              f"{missing} missing trigger(s), not {n - m}: cannot tell which images have no trigger "
                              "(use --times exif with images that carry capture times)")
        raise VisionError(f"{n} images but {m} camera triggers: the camera missed {m - n} trigger(s) and "
                          "which ones cannot be told without image times (use images with EXIF capture times)")
    e = np.asarray(image_t, float)
    if len(e) != n:
        raise ValueError("image_t: one time per image expected")
    tol = 0.35 * dt
    best, solutions = -1, {}
    for i in range(min(n, 3)):
        for j in range(m):
            o = g[j] - e[i]
            pred = e + o
            k = np.clip(np.searchsorted(g, pred), 1, m - 1)
            k = np.where(np.abs(g[k - 1] - pred) <= np.abs(g[k] - pred), k - 1, k)
            ok = np.abs(g[k] - pred) < tol
            if np.any(np.diff(k[ok]) <= 0):
                continue                                              # two images on one trigger
            score = int(ok.sum())
            key = tuple(np.where(ok, k, -1))
            if score > best:
                best, solutions = score, {key: o}
            elif score == best:
                solutions.setdefault(key, o)
    if best < min(n, m) - max(1, min(n, m) // 10) or best < 2:
        raise VisionError(f"{n} images and {m} camera triggers: their times do not line up under any clock offset "
                          f"(best: {max(best, 0)} matches within {tol:.3g} s)")
    if len(solutions) > 1:
        raise VisionError(f"{n} images and {m} camera triggers: {len(solutions)} different matchings fit equally "
                          "well (image times too coarse for the trigger interval?); refusing an ambiguous match")
    (key, o), = solutions.items()
    k = np.asarray(key)
    ok = k >= 0
    t = np.where(ok, g[np.clip(k, 0, None)], e + o)
    if np.any(np.diff(t) <= 0):
        raise VisionError("matched image times do not increase; refusing the match")
    used = set(k[ok].tolist())
    return TriggerMatch(t, ~ok, np.asarray([j for j in range(m) if j not in used], int))


def trigger_capture_times(paths, log_path, image_t=None, config=None) -> CaptureTimes:
    """Images (in order) timed by the camera triggers of an autopilot log."""
    from fgloc.telemetry import read_log

    imp = read_log(log_path, config)
    cam = imp.report.camera
    if cam is None:
        raise VisionError(f"{log_path}: no camera trigger messages (CAM, TRIG, CAMERA_FEEDBACK, CAMERA_TRIGGER) "
                          "in this log")
    if cam.t is None:
        raise VisionError(f"{log_path}: the camera triggers carry Unix times only and the log has no clock "
                          "(SYSTEM_TIME or GPS) to put them on the autopilot's clock")
    try:
        match = match_triggers(cam.t, len(paths), image_t)
    except VisionError as exc:
        raise VisionError(f"{log_path}: {cam.source} triggers: {exc}") from None
    names = [Path(p).name for p in paths]
    notes = [f"{len(paths)} images matched to {len(cam.t)} {cam.source} messages of {Path(log_path).name}"]
    if match.interpolated.any():
        bad = [names[i] for i in np.flatnonzero(match.interpolated)]
        notes.append(f"{len(bad)} trigger(s) missing from the log; timed between their neighbours: "
                     + ", ".join(bad[:8]) + (" ..." if len(bad) > 8 else ""))
    if len(match.unmatched_triggers):
        notes.append(f"{len(match.unmatched_triggers)} trigger(s) without an image (the camera missed them) at t = "
                     + ", ".join(f"{cam.t[j]:.3f}" for j in match.unmatched_triggers[:8]) + " s")
    origin = imp.report.unix_offset
    if origin is None:
        notes.append("the log has no Unix clock: flight.yaml gets no time_origin_unix")
    return CaptureTimes(tuple(paths), match.t, origin, 0.0, tuple(notes))


# --------------------------------------------------------------------------- video
def video_frames(path, out_dir, progress: bool = False) -> tuple[list[str], np.ndarray]:
    """Extract every frame of a video to ``out_dir/frame_NNNNNN.png`` (lossless) and return
    the names and the video's own per-frame times (s, ``CAP_PROP_POS_MSEC``).

    Raises VisionError when the file cannot be opened as a video, has no frames, ends before
    the frame count its header announces (a truncated file), or has no usable timestamps.
    """
    import cv2
    from tqdm import tqdm

    path = Path(path)
    if not path.is_file():
        raise VisionError(f"{path}: file not found")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise VisionError(f"{path}: cannot be opened as a video (damaged or truncated file?)")
        announced = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        names, t = [], []
        bar = tqdm(total=announced or None, desc="frames", unit="frame", disable=None if progress else True)
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            ms = cap.get(cv2.CAP_PROP_POS_MSEC)           # the frame just decoded
            name = f"frame_{len(names):06d}.png"
            ok_png, buf = cv2.imencode(".png", frame)
            if not ok_png:
                raise VisionError(f"{path}: frame {len(names)} cannot be written as PNG")
            with atomic_path(out_dir / name) as tmp:
                tmp.write_bytes(buf.tobytes())
            names.append(name)
            t.append(ms)
            bar.update(1)
        bar.close()
    finally:
        cap.release()
    if not names:
        raise VisionError(f"{path}: no frame could be decoded (damaged or truncated video?)")
    if announced > 0 and len(names) < announced:
        raise VisionError(f"{path}: the video ends after {len(names)} of the {announced} frames its header "
                          "announces (truncated file?)")
    return names, np.asarray(t, float) / 1000.0


def _video_times(t, path) -> np.ndarray:
    t = np.asarray(t, float)
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise VisionError(f"{path}: the video carries no increasing per-frame timestamps "
                          "(a raw .h264 stream?); give them with --times pts FILE")
    return t - t[0]


# --------------------------------------------------------------------------- the command
@dataclass(frozen=True)
class ImageImport:
    """What :func:`import_images` wrote: ``frames`` (fgloc.flight.Frames), the flight.yaml
    meta it wrote, and notes for the user."""

    out: Path
    frames: object
    meta: object
    notes: tuple[str, ...]


def import_images(src, out, times: str | None = None, pts=None, log=None, utc_offset: float | None = None,
                  force: bool = False, progress: bool = False) -> ImageImport:
    """A folder of images, or a video file, -> ``out/images`` and ``out/frames.csv``
    (plus ``time_origin_unix`` / ``time_offset`` in ``out/flight.yaml`` when known).

    Parameters
    ----------
    src : a folder of png/jpg images or a video file.
    out : the flight folder (created when missing).
    times : ``"exif"``, ``"trigger"`` (needs ``log``), ``"pts"`` (needs ``pts``) or
        ``"video"`` (a video's own timestamps); default ``exif`` for images, ``video`` for a
        video (``pts`` when a pts file is given).
    log : an autopilot log (.bin / .tlog): its camera triggers (``trigger``) and its Unix
        clock (``time_offset`` for ``exif`` times with a time zone).
    utc_offset : the camera clock's time zone (s east of UTC) for EXIF without one.
    force : replace an existing frames.csv.
    An import that fails leaves no images/ (nor ``out``) it created behind.
    """
    src, out = Path(src), Path(out)
    if not src.exists():
        raise VisionError(f"{src}: not found")
    is_video = src.is_file()
    if is_video and src.suffix.lower() not in VIDEO_SUFFIXES:
        raise VisionError(f"{src}: expected a folder of images or a video ({', '.join(VIDEO_SUFFIXES)})")
    if times is None:
        times = "pts" if pts is not None else ("video" if is_video else "exif")
    if times not in TIME_SOURCES:
        raise FglocError(f"--times: expected one of {', '.join(TIME_SOURCES)}, got {times!r}")
    if times == "pts" and pts is None:
        raise FglocError("--times pts needs the timestamps file: --times pts FILE")
    if times == "trigger" and log is None:
        raise FglocError("--times trigger needs the autopilot log: --log LOG")
    if times == "video" and not is_video:
        raise FglocError(f"--times video: {src} is a folder, not a video")
    if is_video and times == "exif":
        raise FglocError(f"--times exif: {src} is a video; video frames carry no EXIF (use its own times or pts)")
    if is_video and times == "video" and src.suffix.lower() in RAW_STREAM_SUFFIXES:
        raise FglocError(f"{src}: a raw {src.suffix} stream carries no per-frame timestamps; "
                         "give them with --times pts FILE (libcamera-vid / raspivid --save-pts)")
    frames_csv = out / "frames.csv"
    if frames_csv.exists() and not force:
        raise FglocError(f"{frames_csv}: already exists (use --force to replace it)")
    images_dir = out / "images"
    if images_dir.is_dir() and any(images_dir.iterdir()) and not force:
        raise FglocError(f"{images_dir}: already holds files (use --force to replace the folder)")
    if times == "pts":
        read_pts(pts)                                  # a bad timestamps file: refused before any image is written
    created = not out.exists()
    try:
        # images and frames.csv appear together: the images are written into a folder beside
        # images/ that takes its place at the end; a failure leaves no image without frames.csv
        with atomic_folder(images_dir) as staging:
            frames, meta, notes = _import_into(src, staging, frames_csv, is_video, times, pts, log, utc_offset,
                                               progress)
    except BaseException:
        if created:
            shutil.rmtree(out, ignore_errors=True)       # only what this import created
        raise
    return ImageImport(out, frames, meta, tuple(notes))


def _import_into(src: Path, staging: Path, frames_csv: Path, is_video: bool, times: str, pts, log, utc_offset,
                 progress: bool):
    """The images of ``src`` into ``staging`` (the new images/), their times, frames.csv and flight.yaml."""
    from fgloc.flight import FlightMeta, Frames, read_flight_meta, write_flight_meta, write_frames

    if is_video:
        names, t_video = video_frames(src, staging, progress)
        sources = names
        if times == "pts":
            cap = pts_capture_times(names, pts)
        elif times == "trigger":
            cap = trigger_capture_times(names, log)
        else:
            cap = CaptureTimes(tuple(names), _video_times(t_video, src), None, None,
                               (f"times from the video's own timestamps ({src.name})",))
    else:
        paths = list_images(src)
        check_image_sizes(paths, progress)
        if times == "exif":
            cap = exif_capture_times(paths, utc_offset, progress)
        elif times == "pts":
            cap = pts_capture_times(paths, pts)
        else:
            image_t = None
            try:
                by_exif = exif_capture_times(paths, utc_offset)
                paths, image_t = list(by_exif.sources), by_exif.t              # in time order
            except VisionError:
                pass                                                           # no usable EXIF: name order
            cap = trigger_capture_times(paths, log, image_t)
        sources = [Path(p).name for p in cap.sources]
        _copy_images(cap.sources, staging, progress)

    notes = list(cap.notes)
    meta_path = frames_csv.parent / "flight.yaml"
    meta = read_flight_meta(meta_path) if meta_path.exists() else FlightMeta()
    offset = cap.time_offset
    if offset is None and log is not None and cap.time_origin_unix is not None:
        from fgloc.telemetry import read_log
        unix_offset = read_log(log).report.unix_offset
        if unix_offset is not None:
            offset = cap.time_origin_unix - unix_offset    # t_log = t_cam + origin - unix_offset
            notes.append(f"time_offset {offset:.3f} s from the camera's clock against the log's "
                         "(good to the camera clock's error; an estimator can refine it)")
    meta = replace(meta, time_origin_unix=cap.time_origin_unix if cap.time_origin_unix is not None
                   else meta.time_origin_unix,
                   time_offset=offset if offset is not None else meta.time_offset)
    frames = Frames(frame=np.arange(len(sources)), t=np.asarray(cap.t, float), file=tuple(str(s) for s in sources))
    write_frames(frames, frames_csv)
    write_flight_meta(meta, meta_path)
    return frames, meta, notes


def check_image_sizes(paths, progress: bool = False) -> tuple[int, int]:
    """The (width, height) all images share; VisionError naming an image that cannot be
    decoded whole (truncated, damaged: :func:`fgloc.vision.pipeline.read_image`) or the
    first one whose size differs from the first image's."""
    from tqdm import tqdm

    from fgloc.vision.pipeline import read_image

    size = first = None
    for p in tqdm(list(paths), desc="check", unit="image", disable=None if progress else True):
        try:
            h, w = read_image(p).shape[:2]
        except VisionError as exc:
            why = str(exc).removeprefix(f"{p}: ")
            raise VisionError(f"{p}: cannot be read as an image ({why}); nothing imported") from None
        s = (w, h)
        if size is None:
            size, first = s, Path(p).name
        elif s != size:
            raise VisionError(f"{p}: {s[0]}x{s[1]} pixels, but {first} is {size[0]}x{size[1]}; "
                              "the images of one flight come from one camera")
    return size


def _copy_images(paths, images_dir: Path, progress: bool) -> None:
    from tqdm import tqdm

    for p in tqdm(list(paths), desc="copy", unit="image", disable=None if progress else True):
        p = Path(p)
        dst = images_dir / p.name
        if dst.exists() and dst.resolve() == p.resolve():
            continue
        with atomic_path(dst) as tmp:
            shutil.copyfile(p, tmp)
