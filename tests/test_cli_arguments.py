"""Command-line arguments a user can get wrong: one line naming the argument, exit status 1,
at once (no traceback, no minutes of work, no terabyte allocation); and ``detect --workers 1``
reports the error that happened, not a misleading one."""
from __future__ import annotations

import os
import shutil
import time

import pytest

from fgloc.cli import main
from tests.foreign_flight import write_foreign_flight


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    root = tmp_path_factory.mktemp("args") / "flight"
    write_foreign_flight(root, n_frames=6)
    return root


def _one_line(argv, capsys) -> str:
    t0 = time.monotonic()
    assert main(argv) == 1, argv
    assert time.monotonic() - t0 < 20, argv
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fgloc: error: "), err
    return err[0]


def test_evaluate_max_dt(flight, capsys):
    gt = str(flight / "groundtruth.csv")
    for value in ("-1", "nan", "inf"):
        line = _one_line(["evaluate", gt, gt, "--max-dt", value], capsys)
        assert "--max-dt" in line and "expected seconds >= 0" in line


def test_simulate_seed(tmp_path, capsys):
    line = _one_line(["simulate", str(tmp_path / "sim"), "--seed", "-1"], capsys)
    assert line == "fgloc: error: --seed: expected an integer in [0, 2**63), got -1"
    assert not (tmp_path / "sim").exists()


@pytest.mark.parametrize("argv,words", [
    (["--altitude", "1e308"], ["--altitude", "(0, 10000]", "1e+308"]),
    (["--altitude", "-3"], ["--altitude"]),
    (["--altitude", "3", "--yaw", "nan"], ["--yaw", "degrees", "nan"]),
    (["--altitude", "3", "--yaw", "1e300"], ["--yaw"]),
])
def test_plan_arguments(flight, tmp_path, capsys, argv, words):
    line = _one_line(["plan", str(flight / "landmarks.yaml"), "--out", str(tmp_path / "p")] + argv, capsys)
    for w in words:
        assert w in line, (w, line)
    assert not (tmp_path / "p").exists()


def test_plan_of_a_layout_too_large_to_map(flight, tmp_path, capsys):
    lm = (flight / "landmarks.yaml").read_text().replace("position: [0, 2, 0]", "position: [90000, 90000, 0]")
    (tmp_path / "landmarks.yaml").write_text(lm)
    line = _one_line(["plan", str(tmp_path / "landmarks.yaml"), "--altitude", "3", "--out", str(tmp_path / "p")],
                     capsys)
    assert "grid points, more than" in line and "plan.grid_step" in line


@pytest.mark.parametrize("argv,words", [
    (["--ids", "0-100000000"], ["--ids", "id 100000000 is outside 0..15"]),
    (["--ids", "3-" + "9" * 5000], ["--ids", "is outside 0..15"]),
    (["--ids", "0", "--dpi", "100000"], ["--dpi", "[10, 600]"]),
    (["--ids", "0", "--dpi", "nan"], ["--dpi"]),
])
def test_landmarks_print_arguments(tmp_path, capsys, argv, words):
    line = _one_line(["landmarks", "print", "--out", str(tmp_path / "sheets")] + argv, capsys)
    for w in words:
        assert w in line, (w, line)


# ---------------------------------------------------------------- detect --workers 1
from tests.test_vision_pipeline import rendered  # noqa: E402,F401  (the rendered 6-frame flight fixture)


def test_detect_in_process_reports_the_real_error(rendered, tmp_path, monkeypatch):
    from fgloc.vision import pipeline
    from fgloc.vision.detector import Detector

    root = tmp_path / "flight"
    shutil.copytree(rendered[0], root)

    def broken(self, image):
        raise RuntimeError("detector bug on purpose")

    monkeypatch.setattr(Detector, "detect", broken)
    with pytest.raises(RuntimeError, match="detector bug on purpose"):   # not an AttributeError about cf.process
        pipeline.detect_flight(root, workers=1, progress=False, force=True)


def test_detect_skips_an_image_that_is_a_fifo(rendered, tmp_path):
    from fgloc.vision import pipeline

    root = tmp_path / "flight"
    shutil.copytree(rendered[0], root)
    img = root / "images" / "frame_000002.png"
    img.unlink()
    os.mkfifo(img)
    report = pipeline.detect_flight(root, workers=1, progress=False, force=True)   # would block on the FIFO
    assert report.skipped["unreadable"] == 1 and report.used == 5


@pytest.mark.parametrize("argv,dest,value", [
    (["import-reference", "x.pos", "--flight", "f", "--origin", "-35.36,149.16,580"], "origin", "-35.36,149.16,580"),
    (["import-reference", "x.pos", "--flight", "f", "--o-la", "-0.3", "--lever-arm", "-0.1,0,0.2"], "o_la", -0.3),
    (["import-reference", "x.pos", "--flight", "f", "--lever-arm", "-0.1,0,0.2"], "lever_arm", "-0.1,0,0.2"),
    (["import-images", "src", "--out", "o", "--utc-offset", "-05:00"], "utc_offset", "-05:00"),
    (["evaluate", "a", "b", "--offset", "-1e-3"], "offset", -0.001),
    (["evaluate", "a", "b", "--offset", "-.5"], "offset", -0.5),
])
def test_negative_numbers_are_values_in_every_option(argv, dest, value):
    from fgloc.cli import build_parser
    assert getattr(build_parser().parse_args(argv), dest) == value


def test_a_dash_word_is_still_an_option(capsys):
    from fgloc.cli import build_parser
    with pytest.raises(SystemExit):
        build_parser().parse_args(["evaluate", "a", "b", "--offset", "-x"])
    assert "expected one argument" in capsys.readouterr().err
