"""Every command over the real third-party files in ``../shared/data`` (and damaged copies):
no traceback, no hang (each run under a timeout), every failure one line naming what failed
and a non-zero exit.

The runs are in-process (:func:`fgloc.cli.main`); a run that raises anything but the
project's own errors, or outlasts its timeout, fails the test with the command line.
"""
from __future__ import annotations

import shutil
import signal
import traceback
from pathlib import Path

import numpy as np
import pytest

from fgloc.cli import main
from tests.conftest import SHARED_DATA

EXIF = SHARED_DATA / "exif"
MAVLINK = SHARED_DATA / "mavlink"
CALIB = SHARED_DATA / "opencv-calibration"
TRAJ = SHARED_DATA / "trajectories"

#: The DSCN files are one camera's three-image sequence (sub-second-free EXIF times).
SEQUENCE = ("DSCN0010.jpg", "DSCN0012.jpg", "DSCN0021.jpg")
TIMEOUT_S = 60


def _names(folder: Path, pattern: str) -> list[str]:
    return sorted(p.name for p in folder.glob(pattern)) if folder.is_dir() else []


def _need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared data {path} is not present")
    return path


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout()


def cli(capsys, *argv, timeout: float = TIMEOUT_S) -> tuple[int, str, str]:
    """Run ``fgloc ARGV`` in-process; (exit status, stdout, stderr).  A traceback or a hang
    fails the test; a failure must end in one ``fgloc: error:`` line."""
    argv = [str(a) for a in argv]
    capsys.readouterr()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        code = main(argv)
    except _Timeout:
        pytest.fail(f"fgloc {' '.join(argv)}: no answer within {timeout} s")
    except SystemExit as exc:            # argparse: a usage error is a bug of the test's command line
        pytest.fail(f"fgloc {' '.join(argv)}: exited {exc.code} from the argument parser")
    except BaseException:                # noqa: BLE001 -- any traceback is what this module hunts
        pytest.fail(f"fgloc {' '.join(argv)}: traceback\n{traceback.format_exc()}")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    if code != 0:
        assert code == 1, (argv, code, err)
        errors = [line for line in err.splitlines() if line.startswith("fgloc: error:")]
        assert len(errors) == 1 and err.rstrip().splitlines()[-1] == errors[0], err
    return code, out, err


def _error(err: str) -> str:
    return err.rstrip().splitlines()[-1]


def _telemetry(path: Path, t_end: float, rate: float = 10.0) -> None:
    """A level hover over [0, t_end] s as a plain telemetry.csv (the spec's header)."""
    t = np.arange(0.0, t_end + 1e-9, 1.0 / rate)
    rows = ["t,vn,ve,vd,roll,pitch,yaw"] + [f"{v:.3f},0,0,0,0,0,0" for v in t]
    path.write_text("\n".join(rows) + "\n")


def _camera(path: Path, width: int = 640, height: int = 480) -> None:
    f = 0.9 * width
    path.write_text(f"image_size: [{width}, {height}]\n"
                    f"K: [[{f}, 0, {width / 2}], [0, {f}, {height / 2}], [0, 0, 1]]\n"
                    "dist: [0.0, 0.0, 0.0, 0.0, 0.0]\n"
                    "R_body_camera: [[0, 1, 0], [1, 0, 0], [0, 0, -1]]\n"
                    "t_body_camera: [0.0, 0.0, 0.0]\n")


def _flight_files(capsys, root: Path, t_end: float, width: int = 640, height: int = 480) -> None:
    _camera(root / "camera.yaml", width, height)
    _telemetry(root / "telemetry.csv", t_end)
    code, _, _ = cli(capsys, "landmarks", "layout", "--thesis", "--out", root / "landmarks.yaml")
    assert code == 0


ESTIMATE = (("detect", "--workers", "1", "--no-progress"), ("smooth", "--no-progress"),
            ("smooth", "--no-progress", "--no-calibration"), ("ukf", "--no-progress"))


# --------------------------------------------------------------------------- real photos, no landmark
def test_calibration_photos_as_a_flight_end_in_one_line(tmp_path, capsys):
    """The 13 calibration photos (640x480, a chessboard but no landmark sheet) as a flight:
    detect writes no row and says so; every estimator ends in one line."""
    _need(CALIB)
    root = tmp_path / "flight"
    (root / "images").mkdir(parents=True)
    names = _names(CALIB, "left*.jpg")
    for n in names:
        shutil.copy(CALIB / n, root / "images" / n)
    (root / "frames.csv").write_text("frame,t,file\n" + "".join(f"{i},{0.2 * i:.1f},{n}\n"
                                                               for i, n in enumerate(names)))
    _flight_files(capsys, root, t_end=0.2 * len(names) + 1.0)
    code, out, _ = cli(capsys, "check", root)
    assert code == 0 and f"{len(names)}" in out
    for argv in ESTIMATE:
        code, _, err = cli(capsys, argv[0], root, *argv[1:])
        if argv[0] == "detect":
            assert code == 0, err
            assert (root / "detections.csv").read_text().count("\n") == 1     # the header only
        else:
            assert code == 1 and "landmark" in _error(err), err
    code, _, err = cli(capsys, "report", root, "--no-progress")
    assert code in (0, 1)


def test_exif_sequence_imported_and_run_ends_in_one_line(tmp_path, capsys):
    """The real three-image sequence through import-images, check and every estimator."""
    src = tmp_path / "photos"
    src.mkdir()
    for n in SEQUENCE:
        shutil.copy(_need(EXIF / n), src / n)
    root = tmp_path / "flight"
    code, _, _ = cli(capsys, "import-images", src, "--out", root, "--times", "exif", "--no-progress")
    assert code == 0
    _flight_files(capsys, root, t_end=600.0)
    code, _, _ = cli(capsys, "check", root)
    assert code == 0
    for argv in ESTIMATE:
        code, _, err = cli(capsys, argv[0], root, *argv[1:])
        assert code == (0 if argv[0] == "detect" else 1), err


@pytest.mark.parametrize("name", _names(EXIF, "*.jpg") or ["(no exif data)"])
def test_every_exif_jpeg_through_import_check_and_detect(tmp_path, capsys, name):
    src = tmp_path / "photos"
    src.mkdir()
    shutil.copy(_need(EXIF / name), src / name)
    root = tmp_path / "flight"
    code, _, err = cli(capsys, "import-images", src, "--out", root, "--times", "exif", "--no-progress")
    if name == "corrupted.jpg":                   # a damaged file is refused, named, nothing left behind
        assert code == 1 and not (root / "images").exists()
    if code:
        assert name in _error(err)
        assert not (root / "images").exists()
        return
    _flight_files(capsys, root, t_end=10.0)
    code, _, err = cli(capsys, "check", root)
    if code:
        assert name in _error(err)                # a real photo's size is not 640x480: named
    code, _, err = cli(capsys, "detect", root, "--workers", "1", "--no-progress")
    if code:
        assert "images" in _error(err)


@pytest.mark.parametrize("name", _names(EXIF, "*.jpg") or ["(no exif data)"])
def test_every_exif_jpeg_cut_in_half_is_named(tmp_path, capsys, name):
    data = _need(EXIF / name).read_bytes()
    root = tmp_path / "flight"
    (root / "images").mkdir(parents=True)
    (root / "images" / name).write_bytes(data[: len(data) // 2])
    (root / "frames.csv").write_text(f"frame,t,file\n0,0.0,{name}\n")
    _flight_files(capsys, root, t_end=10.0)
    code, _, err = cli(capsys, "check", root)
    assert code == 1 and name in _error(err)
    code, _, err = cli(capsys, "detect", root, "--workers", "1", "--no-progress")
    assert code == 1


# --------------------------------------------------------------------------- autopilot logs
LOGS = _names(MAVLINK, "*.[bBt][iIl][nNo]*")


@pytest.mark.slow                                  # eleven imports of each log: seconds per log
@pytest.mark.parametrize("name", LOGS or ["(no mavlink data)"])
def test_every_log_and_ten_cuts_of_it_import_or_end_in_one_line(tmp_path, capsys, name):
    log = _need(MAVLINK / name)
    data = log.read_bytes()
    code, _, err = cli(capsys, "import-telemetry", log, "--out", tmp_path / "whole.csv")
    assert code == 0, err
    rng = np.random.default_rng(18)
    for k, cut in enumerate(sorted(rng.integers(1, len(data), 10))):
        part = tmp_path / f"cut{k}{log.suffix}"
        part.write_bytes(data[:cut])
        code, _, err = cli(capsys, "import-telemetry", part, "--out", tmp_path / f"cut{k}.csv")
        if code:
            assert part.name in _error(err)


# --------------------------------------------------------------------------- trajectories
def test_real_trajectories_evaluate(capsys):
    for ref, est in (("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"),
                     ("V102_groundtruth.csv", "V102.txt")):
        code, out, err = cli(capsys, "evaluate", _need(TRAJ / ref), TRAJ / est, "--align", "se3")
        assert code == 0 and "rmse" in out, err
    # a reference against itself cut short: still a result, never a crash
    code, _, err = cli(capsys, "evaluate", TRAJ / "V102.txt", TRAJ / "freiburg1_xyz-rgbdslam.txt")
    assert code == 1 and "freiburg1_xyz-rgbdslam.txt" in _error(err)


# --------------------------------------------------------------------------- calibration photos
def test_calibration_photos_calibrate_and_the_exif_photos_end_in_one_line(tmp_path, capsys):
    _need(CALIB)
    code, _, err = cli(capsys, "calibrate", str(CALIB / "left*.jpg"), "--pattern", "9x6", "--square", "0.025",
                         "--out", tmp_path / "camera.yaml")
    assert code == 0, err
    code, _, err = cli(capsys, "calibrate", str(_need(EXIF) / "*.jpg"), "--pattern", "9x6", "--square", "0.025",
                         "--out", tmp_path / "exif.yaml")
    assert code == 1 and not (tmp_path / "exif.yaml").exists()


def test_every_log_and_trajectory_through_import_reference(tmp_path, capsys):
    """Into a flight of the real photo sequence (EXIF times in a stated zone): no real log
    holds an RTK fix, no real trajectory shares the photos' clock; each says so in one line."""
    src = tmp_path / "photos"
    src.mkdir()
    for n in SEQUENCE:
        shutil.copy(_need(EXIF / n), src / n)
    root = tmp_path / "flight"
    code, _, _ = cli(capsys, "import-images", src, "--out", root, "--times", "exif", "--utc-offset", "-03:00",
                       "--no-progress")
    assert code == 0 and "time_origin_unix" in (root / "flight.yaml").read_text()
    _flight_files(capsys, root, t_end=600.0)
    for f in [MAVLINK / n for n in LOGS] + [TRAJ / n for n in _names(TRAJ, "*.txt") + _names(TRAJ, "*.csv")]:
        code, _, err = cli(capsys, "import-reference", f, "--flight", root, "--origin", "-35.36,149.16,580",
                             "--o-la", "-0.3", "--out", tmp_path / "gt.csv")
        assert code == 1 and f.name in _error(err), err
        assert not (tmp_path / "gt.csv").exists()
