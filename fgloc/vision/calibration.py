"""Camera calibration from chessboard photos (thesis section 5.1).

OpenCV's method (Zhang): ``cv2.findChessboardCorners`` + ``cv2.cornerSubPix`` on every image,
then ``cv2.calibrateCamera`` for K and the distortion k1, k2, p1, p2 (k3 only when asked:
narrow lenses do not need it, it trades against k1 and k2, and GTSAM's Cal3DS2 has no k3),
or ``cv2.fisheye.calibrate`` for the equidistant lens (k1..k4).  The result is the spec's
camera.yaml (section 2) with the overall RMS and each view's reprojection error written as
YAML comments beside it; views whose error stands out are named as outliers.

Images that cannot be read, that differ in size from the first readable one, or in which the
board is not found are skipped with a warning and listed in the result; when fewer than
``MIN_VIEWS`` remain, :class:`~fgloc.errors.VisionError` says why.
"""
from __future__ import annotations

import glob
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import cv2
import numpy as np

from fgloc import camera as camera_model
from fgloc.atomic import atomic_path
from fgloc.errors import VisionError
from fgloc.flight.files import write_camera
from fgloc.flightdata import Camera
from fgloc.frames import R_BODY_CAMERA_THESIS

log = logging.getLogger(__name__)

MIN_VIEWS = 3          #: fewest usable views calibrateCamera is asked to work with
MODELS = ("plumb_bob", "equidistant")
#: A view is an outlier when its RMS reprojection error exceeds this many times the median view's.
OUTLIER_FACTOR = 2.0
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)   # OpenCV tutorial


@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate_images` found.

    camera : Camera (thesis mounting, ``t_body_camera = 0``; edit camera.yaml for others)
    rms : float, overall RMS reprojection error (cv2.calibrateCamera's), pixels
    views : tuple of (path, rms_px), the images used and each one's RMS reprojection error
    not_found : tuple of paths where the board was not found
    skipped : tuple of (path, reason) for unreadable or wrongly sized images
    pattern : (columns, rows) of inner corners; square : square size, metres
    corners : per used view, (n, 2) the corners found, pixels
    residuals : per used view, (n, 2) reprojected minus found, pixels
    outliers : the views whose RMS exceeds ``OUTLIER_FACTOR`` times the median view's
    fit_k3 : whether k3 was estimated (plumb_bob)
    intrinsics_sigma : 1-sigma of fx, fy, cx, cy, k1, k2, p1, p2 (OpenCV's
        ``stdDeviationsIntrinsics``; plumb_bob), the smoother's lens prior
    """

    camera: Camera
    rms: float
    views: tuple[tuple[Path, float], ...]
    not_found: tuple[Path, ...]
    skipped: tuple[tuple[Path, str], ...]
    pattern: tuple[int, int]
    square: float
    corners: tuple[np.ndarray, ...] = ()
    residuals: tuple[np.ndarray, ...] = ()
    outliers: tuple[Path, ...] = ()
    fit_k3: bool = False
    intrinsics_sigma: tuple[float, ...] | None = None


def expand_images(sources: str | Path | Iterable[str | Path]) -> list[Path]:
    """Image paths from a glob pattern, a file, or a list of either (sorted per pattern,
    duplicates dropped, order kept).  Nothing matching -> VisionError."""
    if isinstance(sources, (str, Path)):
        sources = [sources]
    out: list[Path] = []
    for src in sources:
        s = str(src)
        if glob.has_magic(s):
            matches = sorted(glob.glob(s))
            if not matches:
                raise VisionError(f"{s}: no file matches this pattern")
            out.extend(Path(m) for m in matches)
        else:
            out.append(Path(s))
    seen, unique = set(), []
    for p in out:
        if p not in seen:
            seen.add(p)
            unique.append(p)
    if not unique:
        raise VisionError("no calibration images given")
    return unique


#: Inner corners per side of a calibration board: printed boards have tens; a side beyond
#: this is a typo (and would ask OpenCV for gigabytes of corner buffers).
MAX_PATTERN_SIDE = 200


def parse_pattern(text: str) -> tuple[int, int]:
    """``"9x6"`` -> (9, 6) inner corners (columns, rows)."""
    try:
        cols, rows = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise VisionError(f"--pattern: expected COLUMNSxROWS of inner corners such as 9x6, got {text!r}") from None
    return _check_pattern((cols, rows), text)


def _check_pattern(pattern, text) -> tuple[int, int]:
    cols, rows = pattern
    if cols < 2 or rows < 2:
        raise VisionError(f"--pattern: expected at least 2x2 inner corners, got {text!r}")
    if cols > MAX_PATTERN_SIDE or rows > MAX_PATTERN_SIDE:
        raise VisionError(f"--pattern: expected at most {MAX_PATTERN_SIDE} inner corners per side (a printed "
                          f"board has tens), got {text!r}")
    return cols, rows


def board_points(pattern: tuple[int, int], square: float) -> np.ndarray:
    """(cols * rows, 3) float32 inner corners of the board in its own plane (z = 0), metres,
    in ``cv2.findChessboardCorners`` order (row by row)."""
    cols, rows = pattern
    obj = np.zeros((rows * cols, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    return obj


#: How many of the views that show the board are searched for a larger one.
LARGER_BOARD_VIEWS = 3


def larger_board(paths, pattern: tuple[int, int]) -> tuple[tuple[int, int], Path] | None:
    """The first ``pattern`` grown by one inner corner in either dimension that
    ``cv2.findChessboardCorners`` also finds in one of ``paths`` (views where ``pattern``
    was found), with that view; None when the board is no larger than ``pattern``."""
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    for path in paths:
        gray, _ = _read_gray(Path(path))
        if gray is None:
            continue
        for bigger in ((pattern[0] + 1, pattern[1]), (pattern[0], pattern[1] + 1)):
            if cv2.findChessboardCorners(gray, bigger, flags=flags)[0]:
                return bigger, Path(path)
    return None


def find_board(gray: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """(n, 2) float32 sub-pixel inner corners of a ``pattern`` board in ``gray``, or None."""
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, pattern, flags=flags)
    if not found:
        return None
    corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), _SUBPIX_CRITERIA)
    return corners.reshape(-1, 2)


def _read_gray(path: Path) -> tuple[np.ndarray | None, str]:
    """(gray image, "") or (None, why) -- the detector pipeline's reader and its reasons
    (missing, empty, truncated, unreadable), without the file name the caller lists."""
    from fgloc.vision.pipeline import read_image

    try:
        return read_image(path), ""
    except VisionError as exc:
        return None, str(exc).removeprefix(f"{path}: ")


def calibrate_images(sources, pattern: tuple[int, int] = (9, 6), square: float = 0.025, progress: bool = True,
                     R_body_camera=R_BODY_CAMERA_THESIS, t_body_camera=(0.0, 0.0, 0.0), model: str = "plumb_bob",
                     fit_k3: bool = False) -> CalibrationResult:
    """Calibrate a camera from photos of a chessboard.

    Parameters
    ----------
    sources : str, Path or list of them
        Image files or glob patterns (quoted, so the shell leaves them alone).
    pattern : (columns, rows)
        Inner corners of the board (OpenCV's ``patternSize``).
    square : float
        Square edge, metres (gives the extrinsics their scale; K does not depend on it).
    progress : bool
        tqdm bar over the images on stderr.
    model : ``"plumb_bob"`` (k1, k2, p1, p2[, k3]) or ``"equidistant"`` (fisheye, k1..k4).
    fit_k3 : plumb_bob only: also estimate k3 (for wide lenses; off by default).

    Returns
    -------
    CalibrationResult
    """
    from tqdm import tqdm

    pattern = _check_pattern((int(pattern[0]), int(pattern[1])), f"{pattern[0]}x{pattern[1]}")
    if model not in MODELS:
        raise VisionError(f"--model: expected one of {', '.join(MODELS)}, got {model!r}")
    if not (square > 0 and np.isfinite(square)):
        raise VisionError(f"--square: expected a positive size in metres, got {square!r}")
    paths = expand_images(sources)
    obj = board_points(pattern, square)
    size = None
    used, image_points, not_found, skipped = [], [], [], []
    for path in tqdm(paths, desc="calibrate", unit="image", disable=None if progress else True):
        gray, why = _read_gray(path)
        if gray is None:
            log.warning("%s: skipped: %s", path, why)
            skipped.append((path, why))
            continue
        shape = (gray.shape[1], gray.shape[0])
        if size is None:
            size = shape
        elif shape != size:
            why = f"image is {shape[0]}x{shape[1]}, the first image is {size[0]}x{size[1]}"
            log.warning("%s: skipped: %s", path, why)
            skipped.append((path, why))
            continue
        corners = find_board(gray, pattern)
        if corners is None:
            log.warning("%s: skipped: no %dx%d chessboard found", path, *pattern)
            not_found.append(path)
            continue
        used.append(path)
        image_points.append(corners.reshape(-1, 1, 2).astype(np.float32))
    if len(used) < MIN_VIEWS:
        raise VisionError(
            f"calibration needs at least {MIN_VIEWS} images showing the {pattern[0]}x{pattern[1]} board; "
            f"got {len(used)} of {len(paths)} ({len(not_found)} without the board, {len(skipped)} unreadable "
            f"or of another size)")
    larger = larger_board(used[:LARGER_BOARD_VIEWS], pattern)
    if larger is not None:
        bigger, where = larger
        raise VisionError(
            f"{where}: the photos hold a larger board than --pattern {pattern[0]}x{pattern[1]} (a "
            f"{bigger[0]}x{bigger[1]} board of inner corners is found too): OpenCV would fit a sub-board of it, "
            f"with a deceptively low RMS; give --pattern {bigger[0]}x{bigger[1]}")
    intrinsics_sigma = None
    if model == "equidistant":
        flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
        crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
        try:
            rms, K, dist, rvecs, tvecs = cv2.fisheye.calibrate(
                [obj.reshape(-1, 1, 3).astype(np.float64)] * len(used),
                [ip.astype(np.float64) for ip in image_points], size, None, None, flags=flags, criteria=crit)
        except cv2.error as exc:
            raise VisionError(f"the equidistant (fisheye) calibration did not converge on these {len(used)} views "
                              f"({str(exc).strip().splitlines()[-1][:100]})") from None
        dist = np.asarray(dist, float).ravel()[:4].copy()
    else:
        flags = 0 if fit_k3 else cv2.CALIB_FIX_K3
        rms, K, dist, rvecs, tvecs, std_in, _, _ = cv2.calibrateCameraExtended(
            [obj.reshape(-1, 1, 3)] * len(used), image_points, size, None, None, flags=flags)
        dist = np.asarray(dist, float).ravel()[:5].copy()
        std_in = np.asarray(std_in, float).ravel()          # fx fy cx cy k1 k2 p1 p2 k3 ...
        intrinsics_sigma = tuple(float(v) for v in std_in[:8])
    # camera.yaml carries what the flight's uncertainty rests on: the corner noise (the RMS
    # reprojection error) and, where OpenCV gives it, the lens's own 1-sigma (spec v3)
    lens_sigma = None if intrinsics_sigma is None else np.asarray(std_in[:4 + len(dist)], float)
    camera = Camera(image_size=(int(size[0]), int(size[1])), K=np.asarray(K, float), dist=dist,
                    R_body_camera=np.asarray(R_body_camera, float), t_body_camera=np.asarray(t_body_camera, float),
                    distortion_model=model, pixel_sigma=float(rms), intrinsics_sigma=lens_sigma)
    views, corners, residuals = [], [], []
    for path, ip, rv, tv in zip(used, image_points, rvecs, tvecs):
        R, _ = cv2.Rodrigues(np.asarray(rv, float))
        proj = camera_model.project(obj.astype(float) @ R.T + np.asarray(tv, float).ravel(), camera)
        res = proj - ip.reshape(-1, 2)
        views.append((path, float(np.sqrt(np.mean(np.sum(res ** 2, axis=1))))))
        corners.append(ip.reshape(-1, 2).astype(float))
        residuals.append(res)
    med = float(np.median([e for _, e in views]))
    outliers = tuple(p for p, e in views if e > OUTLIER_FACTOR * med)
    return CalibrationResult(camera, float(rms), tuple(views), tuple(not_found), tuple(skipped), pattern, float(square),
                             tuple(corners), tuple(residuals), outliers, bool(fit_k3 and model == "plumb_bob"),
                             intrinsics_sigma)


def report_lines(result: CalibrationResult) -> list[str]:
    """Human-readable summary: RMS, every view's error, the images skipped."""
    c = result.camera
    K = c.K
    lines = [
        f"calibrated from {len(result.views)} images ({result.pattern[0]}x{result.pattern[1]} inner corners, "
        f"{result.square * 1000:g} mm squares), image size {c.image_size[0]}x{c.image_size[1]}",
        f"RMS reprojection error: {result.rms:.4f} px",
        f"fx {K[0, 0]:.3f}  fy {K[1, 1]:.3f}  cx {K[0, 2]:.3f}  cy {K[1, 2]:.3f}",
        (f"lens {c.distortion_model}, dist (k1 k2 k3 k4): " if c.distortion_model == "equidistant" else
         f"lens plumb_bob ({'k3 fitted' if result.fit_k3 else 'k3 fixed at 0'}), dist (k1 k2 p1 p2 k3): ")
        + " ".join(f"{v:.6g}" for v in c.dist),
    ]
    if result.intrinsics_sigma is not None:
        lines.append("1-sigma fx fy cx cy k1 k2 p1 p2 (camera.yaml intrinsics_sigma: the smoother's lens prior): "
                     + ", ".join(f"{v:.4g}" for v in result.intrinsics_sigma))
    lines += [
        "per-view RMS reprojection error (px):",
    ]
    out = set(result.outliers)
    lines += [f"  {p.name}: {e:.4f}" + (f"  <- outlier (> {OUTLIER_FACTOR:g} x the median view)" if p in out else "")
              for p, e in result.views]
    for p in result.not_found:
        lines.append(f"  {p.name}: board not found, skipped")
    for p, why in result.skipped:
        lines.append(f"  {p.name}: skipped ({why})")
    if result.fit_k3:
        lines.append("note: k3 was fitted; the smoother's 'corners' measurements (GTSAM Cal3DS2) model "
                     "k1, k2, p1, p2 only")
    if result.outliers:
        lines.append("outlier views (check them, or leave them out and calibrate again): "
                     + ", ".join(p.name for p in result.outliers))
    return lines


def write_calibration(result: CalibrationResult, path) -> Path:
    """Write the spec's camera.yaml with the calibration report as trailing YAML comments,
    atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        write_camera(result.camera, tmp)
        text = tmp.read_text(encoding="utf-8")
        text += "# calibration (fgloc calibrate, OpenCV calibrateCamera)\n"
        text += "".join(f"# {line}\n" for line in report_lines(result))
        tmp.write_text(text, encoding="utf-8")
    return path
