"""Bad flight folders a user (or damage) can produce: each is one line naming the file, the
line or key, and exit status 1 -- never a traceback, a hang or an allocation of gigabytes.

Covers the values ``fgloc check`` used to accept and the estimators then crashed on (a focal
length of 1e-300, pixel_sigma / t_body_camera / z_c / telemetry / ground truth of 1e308, a
100000 x 100000 board), special files in place of flight files (a FIFO, a symlink to
/dev/zero, an oversized file), repeated ids in one frame (valid in spec v2: accepted and
counted), a misspelt config section, and the outputs of one run as one set.
"""
from __future__ import annotations

import json
import os
import shutil

import pytest
import yaml

from fgloc import runs
from fgloc.cli import main
from fgloc.errors import FlightFormatError
from fgloc.fileio import read_limited
from fgloc.flight import read_detections, read_flight
from fgloc.measurements import group_by_frame, repeated_id_rows
from tests.foreign_flight import write_foreign_flight


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    root = tmp_path_factory.mktemp("clean") / "flight"
    write_foreign_flight(root, n_frames=6)
    return root


@pytest.fixture
def flight(clean, tmp_path):
    root = tmp_path / "flight"
    shutil.copytree(clean, root)
    return root


def _error_line(argv, capsys) -> str:
    assert main(argv) == 1, argv
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fgloc: error: "), err
    return err[0]


def _set_yaml(path, keys, value):
    data = yaml.safe_load(path.read_text())
    node = data
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def _set_cell(path, line_no, column, value):
    lines = path.read_bytes().decode().replace("\r\n", "\n").split("\n")
    head = lines[0].split(",")
    cells = lines[line_no - 1].split(",")
    cells[head.index(column)] = value
    lines[line_no - 1] = ",".join(cells)
    path.write_text("\n".join(lines))


# ---------------------------------------------------------------- physical plausibility
YAML_CASES = {
    "focal length 1e-300": ("camera.yaml", ("K", 0, 0), 1e-300, ["key 'K[0][0]'", "fx = 1e-300", "focal length"]),
    "pixel_sigma 1e308": ("camera.yaml", ("pixel_sigma",), 1e308, ["key 'pixel_sigma'", "plausible range"]),
    "t_body_camera 1e308": ("camera.yaml", ("t_body_camera", 0), 1e308, ["key 't_body_camera[0]'", "plausible"]),
    "board of 100000 squares": ("landmarks.yaml", ("squares", 0), 100000, ["key 'squares[0]'", "plausible range"]),
    "landmark yaw in degrees": ("landmarks.yaml", ("landmarks", 0, "yaw"), 90, ["yaw", "radians"]),
    "principal point off the image": ("camera.yaml", ("K", 0, 2), 1e6, ["key 'K[0][2]'", "cx"]),
}


@pytest.mark.parametrize("case", sorted(YAML_CASES))
def test_implausible_yaml_value_is_one_line(flight, capsys, case):
    name, keys, value, words = YAML_CASES[case]
    _set_yaml(flight / name, keys, value)
    for command in ("check", "ukf", "smooth"):
        argv = [command, str(flight)] + ([] if command == "check" else ["--no-progress", "--no-plots"])
        line = _error_line(argv, capsys)
        assert str(flight / name) in line and "line " in line, line
        for w in words:
            assert w in line, (w, line)


CSV_CASES = {
    "z_c of 1e308": ("detections.csv", 3, "z_c", "1e308", ["line 3", "column 'z_c'", "plausible range"]),
    "telemetry vn of 1e308": ("telemetry.csv", 4, "vn", "1e308", ["line 4", "column 'vn'", "plausible range"]),
    "telemetry roll in degrees": ("telemetry.csv", 4, "roll", "45", ["line 4", "column 'roll'", "radians"]),
    "ground truth x of 1e308": ("groundtruth.csv", 2, "x", "1e308", ["line 2", "column 'x'", "plausible range"]),
    "an overflowing number": ("telemetry.csv", 5, "vd", "1e400", ["line 5", "column 'vd'", "out of range"]),
    "corner far off the image": ("detections.csv", 2, "u3", "99999", ["line 2", "u3", "outside the 2592x1944 image"]),
}


@pytest.mark.parametrize("case", sorted(CSV_CASES))
def test_implausible_csv_value_is_one_line(flight, capsys, case):
    name, line_no, column, value, words = CSV_CASES[case]
    _set_cell(flight / name, line_no, column, value)
    for command in ("check", "ukf", "smooth"):
        argv = [command, str(flight)] + ([] if command == "check" else ["--no-progress", "--no-plots"])
        line = _error_line(argv, capsys)
        assert str(flight / name) in line, line
        for w in words:
            assert w in line, (w, line)


def test_check_refuses_a_flight_no_estimator_can_start(flight, capsys):
    (flight / "flight.yaml").write_text("name: late\ntime_offset: 100.0\n")
    line = _error_line(["check", str(flight)], capsys)
    assert "detections.csv" in line and "no camera frame lies inside the telemetry span" in line


# ---------------------------------------------------------------- special files
def test_fifo_in_place_of_telemetry_is_refused_at_once(flight, capsys):
    (flight / "telemetry.csv").unlink()
    os.mkfifo(flight / "telemetry.csv")
    line = _error_line(["check", str(flight)], capsys)          # would block for ever if opened plainly
    assert str(flight / "telemetry.csv") in line and "named pipe" in line


def test_symlink_to_dev_zero_is_refused(flight, capsys):
    (flight / "camera.yaml").unlink()
    (flight / "camera.yaml").symlink_to("/dev/zero")
    line = _error_line(["ukf", str(flight), "--no-progress"], capsys)
    assert str(flight / "camera.yaml") in line and "outside the flight folder" in line


def test_fifo_log_in_place_of_telemetry_is_refused(flight, capsys):
    (flight / "telemetry.csv").unlink()
    os.mkfifo(flight / "telemetry.tlog")
    line = _error_line(["check", str(flight)], capsys)
    assert "telemetry.tlog" in line and "named pipe" in line


def test_oversized_file_names_the_file_and_the_limit(tmp_path):
    p = tmp_path / "detections.csv"
    p.write_bytes(b"x" * 2000)
    with pytest.raises(FlightFormatError, match=r"detections.csv: 1.95 kiB, more than the 1000 bytes"):
        read_limited(p, 1000, FlightFormatError)
    assert read_limited(p, 2000, FlightFormatError) == b"x" * 2000


# ---------------------------------------------------------------- repeated ids (spec v2)
def test_repeated_id_in_a_frame_is_accepted_flagged_and_counted(flight, capsys, tmp_path):
    lines = (flight / "detections.csv").read_text().splitlines()
    second = lines[2].split(",")                       # frame 100's second row: id 1
    second[2] = lines[1].split(",")[2]                 # misread as the first row's id 0
    lines[2] = ",".join(second)
    (flight / "detections.csv").write_text("\n".join(lines) + "\n")
    assert main(["check", str(flight)]) == 0
    assert "2 detections repeat an id within their frame" in capsys.readouterr().out
    det = read_detections(flight / "detections.csv")
    assert repeated_id_rows(det).tolist() == [0, 1]    # both rows: neither can be told right
    f = read_flight(flight)
    groups, _ = group_by_frame(f.detections, f.camera)
    assert groups[100].repeated.tolist()[:2] == [True, True] and groups[100].n_repeated == 2
    assert sum(g.n_repeated for g in groups.values()) == 2
    out = tmp_path / "ukf"
    assert main(["ukf", str(flight), "--no-progress", "--no-plots", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["repeated_id_detections"] == 2


# ---------------------------------------------------------------- configs
def test_misspelt_config_section_is_one_line(flight, tmp_path, capsys):
    cfg = tmp_path / "mine.yaml"
    cfg.write_text("smoothr:\n  measurement:\n    model: corners\n")
    line = _error_line(["smooth", str(flight), "--config", str(cfg), "--no-progress"], capsys)
    assert str(cfg) in line and "unknown section 'smoothr'" in line and "did you mean 'smoother'" in line
    line = _error_line(["ukf", str(flight), "--config", str(cfg), "--no-progress"], capsys)
    assert "unknown section 'smoothr'" in line


# ---------------------------------------------------------------- outputs of one run
def test_an_interrupted_run_leaves_the_previous_outputs_whole(flight, monkeypatch):
    from ukf_baseline import load_ukf_config, run_ukf

    def estimate(f):
        return run_ukf(f, load_ukf_config(), progress=False)

    first = runs.run_on_flight(flight, estimate, progress=False, plots=True)
    before = {p.name: p.read_bytes() for p in first.out_dir.iterdir()}
    assert {"trajectory.tum", "trajectory.csv", "summary.json", "xy.png"} <= set(before)

    lines = (flight / "telemetry.csv").read_text().splitlines()       # a changed flight ...
    _set_cell(flight / "telemetry.csv", 3, "vn", repr(float(lines[2].split(",")[4]) + 0.01))

    def interrupted(*args, **kwargs):                                  # ... and Ctrl-C during the figures
        raise KeyboardInterrupt

    monkeypatch.setattr(runs, "write_plots", interrupted)
    with pytest.raises(KeyboardInterrupt):
        runs.run_on_flight(flight, estimate, progress=False, plots=True)
    after = {p.name: p.read_bytes() for p in first.out_dir.iterdir()}
    assert after == before                                             # no new trajectory beside old figures
    assert not [p for p in first.out_dir.parent.iterdir() if p.name.startswith(".")]   # no temporary left


def test_fingerprint_tells_whether_an_output_belongs_to_the_flight_as_it_is_now(flight):
    from ukf_baseline import load_ukf_config, run_ukf

    done = runs.run_on_flight(flight, lambda f: run_ukf(f, load_ukf_config(), progress=False),
                              progress=False, plots=False)
    summary = json.loads((done.out_dir / "summary.json").read_text())
    assert summary["input_fingerprint"] == runs.input_fingerprint(flight)
    assert runs.output_is_current(flight, done.out_dir)
    lines = (flight / "detections.csv").read_text().splitlines()
    (flight / "detections.csv").write_text("\n".join(lines[:-1]) + "\n")    # one detection fewer
    assert not runs.output_is_current(flight, done.out_dir)
    assert not runs.output_is_current(flight, flight / "out" / "nothing-here")


def test_a_run_never_replaces_a_folder_that_is_not_an_output_folder(flight, capsys):
    line = _error_line(["ukf", str(flight), "--no-progress", "--out", str(flight)], capsys)
    assert "not this estimator's outputs" in line
    assert (flight / "camera.yaml").is_file()
