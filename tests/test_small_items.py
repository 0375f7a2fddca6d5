"""The small things a user trips on: the heading's reference in ``plan``, the log's UTC clock
kept in flight.yaml, a damaged image refused by import-images with nothing left behind, the
report's calibration as values with sigmas, error plots in millimetres fitted to the frames
with landmarks, and the sweep's one-seed answers and many-line plots."""
from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from fgloc.cli import main
from tests.conftest import SHARED_DATA


def test_plan_says_what_the_heading_is_measured_from(tmp_path, capsys):
    assert main(["landmarks", "layout", "--thesis", "--out", str(tmp_path / "landmarks.yaml")]) == 0
    capsys.readouterr()
    assert main(["plan", str(tmp_path / "landmarks.yaml"), "--altitude", "3", "--out", str(tmp_path / "plan"),
                 "--no-progress"]) == 0
    assert re.search(r"heading -?\d+ deg from X_L", capsys.readouterr().out)


def test_import_telemetry_keeps_the_logs_utc_clock_in_flight_yaml(tmp_path, capsys):
    from fgloc.flight import read_flight_meta
    log = SHARED_DATA / "mavlink" / "pilot_0004.BIN"
    if not log.is_file():
        pytest.skip(f"shared data {log} is not present")
    flight = tmp_path / "flight"
    flight.mkdir()
    (flight / "flight.yaml").write_text("time_offset: 0.25\n")
    assert main(["import-telemetry", str(log), "--out", str(flight / "telemetry.csv")]) == 0
    out = capsys.readouterr().out
    unix = float(re.search(r"t_unix = t \+ ([\d.]+) s", out).group(1))       # what it printed
    meta = read_flight_meta(flight / "flight.yaml")
    assert meta.time_offset == 0.25                                         # kept
    assert meta.time_origin_unix == pytest.approx(unix + 0.25, abs=1e-3)    # camera t = 0 <-> telemetry t = 0.25
    assert "stored time_origin_unix" in out
    # a second import keeps what flight.yaml says
    (flight / "flight.yaml").write_text("time_origin_unix: 1000.0\n")
    assert main(["import-telemetry", str(log), "--out", str(flight / "telemetry.csv")]) == 0
    assert read_flight_meta(flight / "flight.yaml").time_origin_unix == 1000.0


def test_import_images_refuses_a_damaged_jpeg_and_leaves_nothing(tmp_path, capsys):
    src = tmp_path / "photos"
    src.mkdir()
    img = (np.arange(120 * 160) % 251).astype(np.uint8).reshape(120, 160)
    for i in range(3):
        cv2.imwrite(str(src / f"img{i}.jpg"), img)
    data = (src / "img1.jpg").read_bytes()
    (src / "img1.jpg").write_bytes(data[: len(data) // 2])
    out = tmp_path / "flight"
    assert main(["import-images", str(src), "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "img1.jpg" in err and "truncated" in err
    assert not out.exists()                                      # nothing it made is left behind
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["import-images", str(src), "--out", str(out), "--no-progress"]) == 1
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]   # the user's folder and file stay


def test_report_calibration_shows_values_and_sigmas():
    from fgloc.report import calibration_html
    cal = {"intrinsics": {"fx": 2571.43, "fy": 2570.5, "cx": 1296.2, "cy": 971.9, "k1": -0.0299, "k2": 0.0198,
                          "p1": 1.1e-5, "p2": -9.8e-6},
           "intrinsics_sigma": {"fx": 0.3536, "fy": 0.35, "cx": 0.70, "cy": 0.65, "k1": 1.4e-4, "k2": 4.8e-4,
                                "p1": 1.1e-5, "p2": 1.1e-5},
           "landmark_yaw_offsets": {"3": 0.01, "4": -0.002}, "landmark_yaw_offsets_sigma": {"3": 0.001, "4": 0.0015},
           "landmark_offsets": {"3": [0.001, -0.002, 0.0]}, "landmark_offsets_sigma": {"3": [0.0005, 0.0006, 0.0007]}}
    html = calibration_html(cal)
    assert "entries" not in html
    assert "2571.43" in html and "0.3536" in html                 # fx with its sigma
    assert "+0.573" in html and "0.0573" in html                  # 0.01 rad = 0.573 deg, its sigma 0.0573 deg
    assert "[0.50, 0.60, 0.70]" in html.replace("+", "")          # the landmark 1-sigma column, mm


def test_per_run_error_plots_are_in_mm_and_fitted_to_the_frames_with_landmarks():
    import fgloc
    from fgloc.evaluation.plots import plot_axis_errors
    from fgloc.sim.config import SimConfig

    res = fgloc.simulate(SimConfig().replace(duration=16.0), seed=2)
    ev = fgloc.evaluate(fgloc.run_ukf(res.flight), res)
    fig = plot_axis_errors(ev)
    vis = ev.with_landmarks
    assert (~vis).any() and vis.any()
    for i, ax in enumerate(fig.axes[:3]):
        lo, hi = ax.get_ylim()
        e = 1000 * ev.err[:, i]
        assert lo <= e[vis].min() and hi >= e[vis].max()          # the frames with landmarks are inside
        assert hi - lo < 1000 * (np.abs(ev.err[:, i]).max() + 3 * ev.sigma[:, i].max())   # not scaled by the climb
        assert "[mm]" in ax.get_ylabel()
        assert any(t.get_text().endswith(" mm") for t in ax.get_legend().get_texts())


def test_one_seed_has_no_conservative_bound_and_many_lines_stay_distinct():
    from fgloc.sweep.aggregate import crossing
    from fgloc.sweep.plots import line_style
    one = crossing([0.0, 0.001, 0.003], np.array([0.002, 0.005, 0.015]), np.full(3, np.nan), 0.01, "max")
    assert one.status == "crossed" and one.value == pytest.approx(0.002) and one.conservative is None
    many = crossing([0.0, 0.001, 0.003], np.array([0.002, 0.005, 0.015]), np.full(3, 0.003), 0.01, "max")
    assert many.conservative is not None and many.conservative < many.value
    styles = [tuple(sorted(line_style(i).items())) for i in range(14)]
    assert len(set(styles)) == 14
