"""Hostile and mistaken inputs over every command, second round: nothing read or written
outside the flight and output folders, no user file deleted, one line and a non-zero exit
for every user mistake, no silent wrong answer.

Each case is a row of a table: what is done to a small flight (or to the command line),
the command, and the words its one-line error (or warning) must hold; some also check that
a file outside the folders is untouched, or that a user's file survives.
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from fgloc.cli import main
from tests.foreign_flight import write_foreign_flight
from tests.processes import alive, children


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
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1, (argv, err)
    assert len(err) >= 1 and err[-1].startswith("fgloc: error: "), err
    return err[-1]


# ---------------------------------------------------------------- paths a flight names
def _victim(tmp_path) -> Path:
    v = tmp_path / "victim"
    v.mkdir(exist_ok=True)
    (v / "important.txt").write_text("keep me\n")
    return v / "important.txt"


PATH_CASES = {
    # name: (flight.yaml text built from the victim path, command, words)
    "detections outside by ..": ("files: {{detections: ../victim/important.txt}}\n", "detect",
                                 ["flight.yaml", "files.detections", "outside the flight folder"]),
    "ground truth absolute": ("files: {{groundtruth: /etc/passwd}}\n", "check",
                              ["files.groundtruth", "outside the flight folder"]),
    "ground truth by ..": ("files: {{groundtruth: ../../x.csv}}\n", "check",
                           ["files.groundtruth", "outside the flight folder"]),
    "camera absolute victim": ("files: {{camera: {victim}}}\n", "ukf", ["files.camera", "outside the flight folder"]),
}


@pytest.mark.parametrize("case", sorted(PATH_CASES))
def test_a_flight_names_no_file_outside_its_folder(flight, tmp_path, capsys, case):
    text, command, words = PATH_CASES[case]
    victim = _victim(tmp_path)
    (flight / "flight.yaml").write_text(text.format(victim=victim))
    argv = [command, flight] + ([] if command == "check" else ["--no-progress"])
    line = _error_line(argv, capsys)
    for w in words:
        assert w in line, (w, line)
    assert victim.read_text() == "keep me\n"
    assert sorted(p.name for p in victim.parent.iterdir()) == ["important.txt"]


def test_a_link_inside_the_folder_to_a_file_outside_is_refused(flight, tmp_path, capsys):
    outside = tmp_path / "elsewhere.csv"
    shutil.copy(flight / "groundtruth.csv", outside)
    (flight / "groundtruth.csv").unlink()
    (flight / "groundtruth.csv").symlink_to(outside)
    line = _error_line(["check", flight], capsys)
    assert "groundtruth.csv" in line and "outside the flight folder" in line


def test_an_out_link_leading_outside_is_not_written_through(flight, tmp_path, capsys):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (flight / "out").symlink_to(elsewhere)
    line = _error_line(["ukf", flight, "--no-progress", "--no-plots"], capsys)
    assert "out" in line and "outside the flight folder" in line
    assert list(elsewhere.iterdir()) == []


USER_FILES = {"notes.md": "my notes\n", "survey.csv": "id,x,y\n1,0,0\n", "sheet.pdf": "%PDF-1.4\n"}


@pytest.mark.parametrize("name", sorted(USER_FILES))
def test_an_output_folder_holding_user_files_is_refused_and_kept(flight, tmp_path, capsys, name):
    out = tmp_path / "D"
    assert main(["ukf", str(flight), "--no-progress", "--no-plots", "--out", str(out)]) == 0
    capsys.readouterr()
    (out / name).write_text(USER_FILES[name])
    line = _error_line(["ukf", flight, "--no-progress", "--no-plots", "--out", out], capsys)
    assert name in line and "not this estimator's outputs" in line
    assert (out / name).read_text() == USER_FILES[name]
    assert (out / "summary.json").is_file()


def test_an_output_folder_of_fgloc_alone_is_replaced(flight, tmp_path, capsys):
    out = tmp_path / "D"
    for _ in range(2):
        assert main(["ukf", str(flight), "--no-progress", "--out", str(out)]) == 0
    names = json.loads((out / ".fgloc-outputs").read_text())
    assert {"summary.json", "trajectory.tum", "trajectory.csv", "xy.png"} <= set(names)
    assert sorted(p.name for p in out.iterdir()) == sorted(names + [".fgloc-outputs"])


def test_simulate_refuses_a_folder_that_holds_files(flight, capsys):
    before = {p.name: p.read_bytes() for p in flight.iterdir()}
    line = _error_line(["simulate", flight, "--seed", 1], capsys)
    assert "not empty" in line and "--force" in line
    assert {p.name: p.read_bytes() for p in flight.iterdir()} == before


def test_simulate_force_replaces_the_whole_folder(flight, capsys):
    (flight / "images").mkdir()
    (flight / "images" / "old.png").write_bytes(b"x")
    assert main(["simulate", str(flight), "--seed", "1", "--force"]) == 0
    assert not (flight / "images").exists()            # no old image left beside the new flight
    assert main(["check", str(flight)]) == 0


# ---------------------------------------------------------------- leftovers after a kill
def test_stale_temporary_output_folders_are_removed_by_the_next_run(flight, capsys):
    import subprocess
    import sys

    out = flight / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()                                         # a pid no process has now
    stale = out / f".ukf.new-{dead.pid}-abc123"
    stale.mkdir()
    (stale / "trajectory.tum").write_text("")
    old = out / ".ukf.new-q1w2e3"                       # without a pid (an older fgloc), old
    old.mkdir()
    os.utime(old, (0, 0))
    assert main(["ukf", str(flight), "--no-progress", "--no-plots"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["ukf"]


# ---------------------------------------------------------------- strict YAML
YAML_CASES = {
    "camera.yaml duplicate pixel_sigma": ("camera.yaml", "pixel_sigma: 0.5\npixel_sigma: 0.05\n",
                                          ["camera.yaml", "duplicate key 'pixel_sigma'", "first on line"]),
    "flight.yaml duplicate time_offset": ("flight.yaml", "time_offset: 0.1\ntime_offset: 0.2\n",
                                          ["flight.yaml", "line 2", "duplicate key 'time_offset'"]),
    "flight.yaml typo time_ofset": ("flight.yaml", "time_ofset: 0.3\n",
                                    ["flight.yaml", "line 1", "unknown key", "did you mean 'time_offset'"]),
    "landmarks.yaml duplicate square_size": ("landmarks.yaml", "square_size: 0.5\n",
                                             ["landmarks.yaml", "duplicate key 'square_size'"]),
}


@pytest.mark.parametrize("case", sorted(YAML_CASES))
def test_duplicate_and_unknown_yaml_keys_are_errors_with_the_line(flight, capsys, case):
    name, text, words = YAML_CASES[case]
    path = flight / name
    path.write_text((path.read_text() if name != "flight.yaml" else "") + text)
    line = _error_line(["check", flight], capsys)
    for w in words:
        assert w in line, (w, line)


def test_a_config_with_a_duplicate_key_is_an_error(flight, tmp_path, capsys):
    cfg = tmp_path / "ukf.yaml"
    cfg.write_text("ukf:\n  gate: false\n  gate: true\n")
    line = _error_line(["ukf", flight, "--no-progress", "--config", cfg], capsys)
    assert "ukf.yaml" in line and "line 3" in line and "duplicate key 'gate'" in line


def test_a_ros_camera_info_with_a_duplicate_key_is_an_error(tmp_path, capsys):
    info = tmp_path / "ost.yaml"
    info.write_text("image_width: 640\nimage_height: 480\nimage_width: 320\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                    "  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_model: plumb_bob\n"
                    "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")
    line = _error_line(["camera", "import", info, "--out", tmp_path / "camera.yaml"], capsys)
    assert "ost.yaml" in line and "duplicate key 'image_width'" in line
    assert not (tmp_path / "camera.yaml").exists()


# ---------------------------------------------------------------- special and huge files
@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe"
    os.mkfifo(path)
    return path


SPECIAL_CASES = {
    "landmarks layout --survey": (lambda f, s, t: ["landmarks", "layout", "--survey", s, "--out", t / "lm.yaml"]),
    "import-reference --survey": (lambda f, s, t: ["import-reference", f / "groundtruth.csv", "--flight", f,
                                                   "--survey", s]),
    "import-reference SRC": (lambda f, s, t: ["import-reference", s, "--flight", f, "--origin", "0,0,0",
                                              "--o-la", "0"]),
    "import-images --times pts": (lambda f, s, t: ["import-images", f, "--out", t / "new", "--times", "pts", s]),
    "camera import": (lambda f, s, t: ["camera", "import", s, "--out", t / "camera.yaml"]),
}


@pytest.mark.parametrize("special", ["fifo", "/dev/zero"])
@pytest.mark.parametrize("case", sorted(SPECIAL_CASES))
def test_a_fifo_or_a_device_named_on_the_command_line_is_refused_at_once(flight, tmp_path, capsys, fifo, special,
                                                                          case):
    if case == "import-reference SRC" or case == "import-reference --survey":
        (flight / "flight.yaml").write_text("time_origin_unix: 1.5e9\n")
    path = fifo if special == "fifo" else Path("/dev/zero")
    line = _error_line(SPECIAL_CASES[case](flight, path, tmp_path), capsys)
    assert str(path) in line, line
    assert not (tmp_path / "new").exists()                      # nothing created by a refused import


def test_a_garbage_csv_is_refused_at_its_first_line_without_reading_the_rest(flight, capsys):
    # a bad header, then bytes that are not UTF-8: a reader holding the whole file would
    # complain about the bytes; the streaming one stops at line 1
    (flight / "telemetry.csv").write_bytes(b"garbage header\n" + b"1,2,3\n" * (1 << 20) + b"\xff\xfe\n")
    line = _error_line(["check", flight], capsys)
    assert "telemetry.csv: line 1" in line and "expected a header line" in line


def test_a_line_without_end_is_refused(flight, capsys):
    (flight / "telemetry.csv").write_bytes(b"t" * (3 << 20))
    line = _error_line(["check", flight], capsys)
    assert "telemetry.csv: line 1" in line and "line longer than" in line


def test_a_large_telemetry_csv_is_read_in_a_few_times_its_size(tmp_path):
    import tracemalloc

    import numpy as np

    from fgloc.flight import read_telemetry

    n = 200_000
    rng = np.random.default_rng(1)
    a = np.column_stack([np.arange(n) * 0.01, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 0.05])
    path = tmp_path / "telemetry.csv"
    with open(path, "w") as f:
        f.write("t,vn,ve,vd,roll,pitch,yaw\n")
        np.savetxt(f, a, fmt="%.17g", delimiter=",")
    size = path.stat().st_size
    tracemalloc.start()
    try:
        tel = read_telemetry(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    np.testing.assert_array_equal(tel.t, a[:, 0])              # parsed exactly (repr round trip)
    np.testing.assert_array_equal(tel.v_ned, a[:, 1:4])
    assert peak < 6 * size, (peak, size)


def test_calibrate_refuses_an_absurd_pattern(tmp_path, capsys):
    line = _error_line(["calibrate", str(tmp_path / "*.png"), "--pattern", "100000x100000"], capsys)
    assert "--pattern" in line and "at most" in line


# ---------------------------------------------------------------- silent wrong answers named
@pytest.fixture(scope="module")
def sim_flight(tmp_path_factory):
    """A simulated thesis flight (ideal world) with its truth."""
    import fgloc

    root = tmp_path_factory.mktemp("sim") / "flight"
    fgloc.write_simulation(fgloc.simulate(seed=1), root)
    return root


@pytest.fixture
def sim(sim_flight, tmp_path):
    root = tmp_path / "sim"
    shutil.copytree(sim_flight, root)
    return root


def _edit_camera(root, edit):
    import yaml
    c = yaml.safe_load((root / "camera.yaml").read_text())
    edit(c)
    (root / "camera.yaml").write_text(yaml.safe_dump(c))


def _edit_landmarks(root, edit):
    import yaml
    c = yaml.safe_load((root / "landmarks.yaml").read_text())
    edit(c)
    (root / "landmarks.yaml").write_text(yaml.safe_dump(c))


def _edit_telemetry(root, edit):
    lines = (root / "telemetry.csv").read_text().splitlines()
    head = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    for r in rows:
        edit({name: i for i, name in enumerate(head)}, r)
    (root / "telemetry.csv").write_text("\n".join([lines[0]] + [",".join(r) for r in rows]) + "\n")


def _enu(col, r):
    r[col["vn"]], r[col["ve"]], r[col["vd"]] = r[col["ve"]], r[col["vn"]], repr(-float(r[col["vd"]]))


def _swap_roll_pitch(col, r):
    r[col["roll"]], r[col["pitch"]] = r[col["pitch"]], r[col["roll"]]


def _degrees(root):
    """roll and pitch as degrees would be (x 57.3), scaled down just enough to stay inside the
    radian ranges the reader enforces (the sneaky case: a flight of small angles)."""
    from fgloc.flight import read_telemetry
    top = float(np.max(np.abs(read_telemetry(root / "telemetry.csv").rpy[:, :2])))
    factor = min(180 / np.pi, 1.5 / top)

    def edit(col, r):
        for name in ("roll", "pitch"):
            r[col[name]] = repr(factor * float(r[col[name]]))
    _edit_telemetry(root, edit)


def _fx_plus_10(c):
    c["K"][0][0] *= 1.1
    c["K"][1][1] *= 1.1


def _smooth_warnings(root, capsys):
    assert main(["smooth", str(root), "--no-progress", "--no-plots"]) == 0
    capsys.readouterr()
    return json.loads((root / "out" / "smoother-batch" / "summary.json").read_text())["warnings"]


def test_the_clean_simulated_flight_draws_no_plausibility_warning(sim, capsys):
    assert main(["check", str(sim)]) == 0
    assert "warning" not in capsys.readouterr().out
    assert _smooth_warnings(sim, capsys) == []


SILENT_CASES = {
    # name: (edit, words in a check warning or None, words in a smoother warning)
    "fx 10 % too large": (lambda r: _edit_camera(r, _fx_plus_10), None,
                          ["intrinsics", "sigma from its prior", "fx / fy wrong"]),
    "velocity in ENU": (lambda r: _edit_telemetry(r, _enu), ["telemetry.csv", "ENU, not NED"],
                        ["camera_misalignment about camera z", "ENU instead of NED"]),
    "roll and pitch swapped": (lambda r: _edit_telemetry(r, _swap_roll_pitch), ["roll and pitch look swapped"],
                               ["roll and pitch look swapped"]),
    "attitude in degrees": (_degrees, ["degrees, not radians"], ["degrees"]),
}


@pytest.mark.parametrize("case", sorted(SILENT_CASES))
def test_a_user_mistake_is_named_never_a_silent_answer(sim, capsys, case):
    edit, check_words, smooth_words = SILENT_CASES[case]
    edit(sim)
    if check_words is not None:
        assert main(["check", str(sim)]) == 0
        out = [line for line in capsys.readouterr().out.splitlines() if "warning" in line]
        assert any(all(w in line for w in check_words) for line in out), out
    code = main(["smooth", str(sim), "--no-progress", "--no-plots"])
    err = capsys.readouterr().err
    if code == 0:
        warnings = json.loads((sim / "out" / "smoother-batch" / "summary.json").read_text())["warnings"]
    else:                                     # a failure must name the cause as well
        warnings = [err.strip().splitlines()[-1]]
    assert any(all(w in line for w in smooth_words) for line in warnings), warnings


MISLEADING_CASES = {
    "pixel_sigma 1e-4": (lambda r: _edit_camera(r, lambda c: c.update(pixel_sigma=1e-4)), "pixel_sigma = 0.0001"),
    "skew equal to fx": (lambda r: _edit_camera(r, lambda c: c["K"][0].__setitem__(1, c["K"][0][0])), "skew"),
    "dist +-1e4": (lambda r: _edit_camera(r, lambda c: c.update(dist=[1e4, -1e4, 0.0, 0.0, 0.0])), "dist[0]"),
    "all landmarks at one point": (lambda r: _edit_landmarks(
        r, lambda c: [m.update(position=[0.0, 0.0, 0.0]) for m in c["landmarks"]]), "all 15 landmarks"),
    "pitch at pi/2": (lambda r: _edit_telemetry(r, lambda col, row: row.__setitem__(col["pitch"], "1.5707963267948966")),
                      "gimbal lock"),
}


@pytest.mark.parametrize("case", sorted(MISLEADING_CASES))
def test_check_flags_and_smooth_names_the_cause(sim, capsys, case):
    edit, words = MISLEADING_CASES[case]
    edit(sim)
    assert main(["check", str(sim)]) == 0
    assert any(words in line for line in capsys.readouterr().out.splitlines() if "warning" in line)
    code = main(["smooth", str(sim), "--no-progress", "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    if code == 0:
        warnings = json.loads((sim / "out" / "smoother-batch" / "summary.json").read_text())["warnings"]
        assert any(words in w for w in warnings), warnings
    else:
        assert code == 1 and err[-1].startswith("fgloc: error: ") and words in err[-1], err


# ---------------------------------------------------------------- leftovers after a failure or a kill
def test_a_failed_image_render_leaves_no_flight_that_check_would_pass(tmp_path, monkeypatch, capsys):
    import fgloc.vision.render as render
    from fgloc.errors import VisionError

    real = render.render_flight

    def fails_half_way(result, out_dir, *args, **kwargs):
        (Path(out_dir) / "images").mkdir(exist_ok=True)
        (Path(out_dir) / "images" / "frame_000000.png").write_bytes(b"\x89PNG")
        raise VisionError("killed half way")              # what a kill or a full disk does mid-render

    monkeypatch.setattr(render, "render_flight", fails_half_way)
    out = tmp_path / "sim"
    line = _error_line(["simulate", out, "--images", "--no-progress"], capsys)
    assert "killed half way" in line
    assert not out.exists() and list(tmp_path.iterdir()) == []
    monkeypatch.setattr(render, "render_flight", real)


def test_a_failed_video_import_leaves_no_images(tmp_path, capsys):
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"\x00" * 4096)      # a header and nothing decodable
    out = tmp_path / "flight"
    _error_line(["import-images", video, "--out", out], capsys)
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process tree from /proc")
def test_detection_workers_die_with_a_killed_parent(tmp_path, capsys):
    import signal
    import subprocess
    import sys
    import time

    sim = tmp_path / "sim.yaml"
    sim.write_text("simulation:\n  trajectory: {kind: hover, climb_time: 2.0, hover_time: 1.0, "
                   "tail_time: 0.0, accel_time: 0.5}\n")
    ren = tmp_path / "render.yaml"
    ren.write_text("render:\n  resolution_scale: 0.25\n  supersample: 1\n")
    root = tmp_path / "flight"
    assert main(["simulate", str(root), "--config", str(sim), "--images", "--render-config", str(ren),
                 "--no-progress"]) == 0
    capsys.readouterr()
    head = (root / "frames.csv").read_text().splitlines()[0]
    images = sorted((root / "images").iterdir())
    many = []
    for k in range(400):                                 # enough frames to keep two workers busy
        src = images[k % len(images)]
        name = f"copy_{k:04d}{src.suffix}"
        shutil.copy(src, root / "images" / name)
        many.append(f"{k},{0.05 * k!r},{name}")
    (root / "frames.csv").write_text("\n".join([head] + many) + "\n")
    (root / "detections.csv").unlink()
    (root / "groundtruth.csv").unlink()
    proc = subprocess.Popen([sys.executable, "-m", "fgloc", "detect", str(root), "--workers", "2", "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ, MPLBACKEND="Agg"))
    try:
        workers: list[int] = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(workers) < 2 and proc.poll() is None:
            workers = [w for c in children(proc.pid) for w in [c] + children(c)]
            time.sleep(0.1)
        assert len(workers) >= 2, "detection never started its workers"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(alive(w) for w in workers):
            time.sleep(0.2)
        assert not [w for w in workers if alive(w)], "detection workers outlived their parent"
    finally:
        if proc.poll() is None:
            proc.kill()


# ---------------------------------------------------------------- one line, never a traceback
ROS = ("image_width: {w}\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
       "  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_model: plumb_bob\n"
       "distortion_coefficients:\n  rows: {rows}\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")
OPENCV_YAML = ("%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
               "   rows: 3\n   cols: 3\n   dt: {dt}\n   data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\n")
OPENCV_XML = ('<?xml version="1.0"?>\n<opencv_storage>\n<image_width>640</image_width>'
              '<image_height>480</image_height>\n<camera_matrix type_id="opencv-matrix"><rows>3</rows><cols>3</cols>'
              '<dt>d</dt><data>500 0 {cx} 0 500 240 0 0 1</data></camera_matrix>{tail}')
CAMERA_FILES = {
    "ROS image_width 1e23": ("ost.yaml", ROS.format(w="1e23", rows=1), "image width"),
    "ROS image_width in words": ("ost.yaml", ROS.format(w='"six hundred"', rows=1), "image width"),
    "ROS rows not matching the data": ("ost.yaml", ROS.format(w=640, rows=2), "does not match"),
    "OpenCV dt: q": ("cam.yml", OPENCV_YAML.format(dt="q"), "not a readable OpenCV FileStorage"),
    "OpenCV YAML truncated": ("cam.yml", OPENCV_YAML.format(dt="d")[:-20], "not a readable OpenCV FileStorage"),
    "OpenCV XML unclosed": ("cam.xml", OPENCV_XML.format(cx=320, tail="\n"), "not a readable OpenCV FileStorage"),
    "OpenCV XML with NaN": ("cam.xml", OPENCV_XML.format(cx="nan", tail="</opencv_storage>\n"), "OpenCV"),
    "OpenCV XML with DOCTYPE": ("cam.xml", '<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY a "b">]>\n'
                                "<opencv_storage><image_width>640</image_width></opencv_storage>\n", "DOCTYPE"),
}


@pytest.mark.parametrize("case", sorted(CAMERA_FILES))
def test_camera_import_of_a_malformed_file_is_one_line(tmp_path, capsys, case):
    name, text, words = CAMERA_FILES[case]
    (tmp_path / name).write_text(text)
    line = _error_line(["camera", "import", tmp_path / name, "--out", tmp_path / "camera.yaml"], capsys)
    assert name in line and words in line, line
    assert not (tmp_path / "camera.yaml").exists()


def test_a_written_file_is_one_its_reader_accepts(tmp_path, capsys):
    for argv, words in ((["--thesis", "--placement-sigma", "-1"], "placement_sigma"),
                        (["--grid", "3x3", "--spacing", "1", "--square-size", "1e9"], "square_size")):
        out = tmp_path / "landmarks.yaml"
        line = _error_line(["landmarks", "layout", *argv, "--out", out], capsys)
        assert words in line and "not written" in line, line
        assert not out.exists()


NAN_OPTIONS = {
    "landmarks layout --placement-sigma": lambda f, t: ["landmarks", "layout", "--thesis", "--placement-sigma", "nan",
                                                        "--out", t / "lm.yaml"],
    "camera export --time-offset": lambda f, t: ["camera", "export", f / "camera.yaml", "--format", "kalibr",
                                                 "--time-offset", "nan", "--out", t / "chain.yaml"],
    "import-reference --o-la": lambda f, t: ["import-reference", f / "groundtruth.csv", "--flight", f,
                                             "--origin=-33.9,18.8,100", "--o-la", "nan"],
    "smooth --lag": lambda f, t: ["smooth", f, "--mode", "fixed-lag", "--lag", "inf"],
}


@pytest.mark.parametrize("case", sorted(NAN_OPTIONS))
def test_a_nan_option_is_one_line(flight, tmp_path, capsys, case):
    argv = NAN_OPTIONS[case](flight, tmp_path)
    line = _error_line(argv, capsys)
    assert case.split()[-1] in line and "finite" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flight"]


def test_a_tilted_sensor_lens_is_refused_by_check(flight, capsys):
    import yaml
    c = yaml.safe_load((flight / "camera.yaml").read_text())
    c["dist"] = [0.0] * 12 + [0.001, 0.001]
    (flight / "camera.yaml").write_text(yaml.safe_dump(c))
    line = _error_line(["check", flight], capsys)
    assert "camera.yaml" in line and "key 'dist'" in line and "tilted-sensor" in line


def test_evaluate_refuses_a_degenerate_sim3_scale(tmp_path, capsys):
    ref, est = tmp_path / "ref.tum", tmp_path / "est.tum"
    ref.write_text("".join(f"{k} {k} {k % 2} {k % 3} 0 0 0 1\n" for k in range(10)))
    est.write_text("".join(f"{k} {k * 1e-9} {(k % 2) * 1e-9} {(k % 3) * 1e-9} 0 0 0 1\n" for k in range(10)))
    line = _error_line(["evaluate", ref, est, "--align", "sim3"], capsys)
    assert "Sim(3)" in line and "scale" in line


def test_a_report_on_a_path_that_is_not_utf8(flight, tmp_path, capsys):
    odd = Path(os.fsdecode(bytes(tmp_path) + b"/f\xfflight"))
    shutil.copytree(flight, odd)
    assert main(["report", str(odd), "--smoother", "--no-progress"]) == 0
    assert (odd / "out" / "report" / "report.html").is_file()


def test_sweep_scheduler_addresses_are_one_line(tmp_path, capsys, monkeypatch):
    from fgloc.sweep import runner
    pytest.importorskip("distributed")                 # the optional fgloc[cluster] extra
    line = _error_line(["sweep", "sweep_tiny", "--scheduler", "not a url", "--out", tmp_path / "o"], capsys)
    assert "--scheduler" in line and "not a url" in line
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT", "1s")
    line = _error_line(["sweep", "sweep_tiny", "--scheduler", "127.0.0.1:1", "--out", tmp_path / "o2"], capsys)
    assert "cannot connect to the Dask scheduler at 127.0.0.1:1" in line


@pytest.mark.parametrize("edit,words", [
    (lambda row: row.pop("estimator"), "'estimator' missing"),
    (lambda row: row.update(rmse_3d="fast"), "'rmse_3d' = 'fast' is not a number"),
])
def test_sweep_report_only_names_a_malformed_row(tmp_path, capsys, edit, words):
    from fgloc.sweep import load_sweep
    plan = load_sweep("sweep_tiny")
    out = tmp_path / "o"
    out.mkdir()
    rows = [{"key": k, "estimator": "ukf", "params": {}, "status": "ok", "rmse_3d": 0.01} for k in plan.keys]
    edit(rows[1])
    (out / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    line = _error_line(["sweep", "sweep_tiny", "--out", out, "--report-only"], capsys)
    assert "results.jsonl: line 2" in line and words in line, line


CALIBRATION_EDITS = {
    "a string offset": (lambda c: c.update(time_offset="soon"), "calibration.time_offset"),
    "a null offset": (lambda c: c.update(time_offset=None), "calibration.time_offset"),
    "a list offset": (lambda c: c.update(time_offset=[0.1, 0.2]), "calibration.time_offset"),
    "a missing fx": (lambda c: c["intrinsics"].pop("fx"), "missing fx"),
    "a NaN sigma": (lambda c: c.update(time_offset_sigma=float("nan")), "calibration.time_offset_sigma"),
    "a negative sigma": (lambda c: c["intrinsics_sigma"].update(k1=-1.0), "calibration.intrinsics_sigma.k1"),
    "a 2-vector misalignment": (lambda c: c.update(camera_misalignment=[0.0, 0.0]), "list of 3 numbers"),
}


@pytest.mark.parametrize("case", sorted(CALIBRATION_EDITS))
def test_fixed_lag_from_an_edited_calibration_is_one_line(flight, tmp_path, capsys, case):
    edit, words = CALIBRATION_EDITS[case]
    names = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")
    cal = {"time_offset": 0.0, "time_offset_sigma": 0.001, "camera_misalignment": [0.0, 0.0, 0.0],
           "camera_misalignment_sigma": [0.001] * 3, "intrinsics": dict(zip(names, [2571.4, 2571.4, 1296, 972, 0, 0, 0, 0])),
           "intrinsics_sigma": dict(zip(names, [0.3, 0.3, 0.5, 0.5, 1e-4, 1e-4, 1e-5, 1e-5]))}
    edit(cal)
    summary = {"estimator": "smoother-batch", "landmark_alignment_angle": 0.3, "landmark_alignment_sigma": 0.01,
               "frames": 6, "frames_with_landmarks": 6, "calibration": cal}
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(summary))
    line = _error_line(["smooth", flight, "--mode", "fixed-lag", "--calibration", path, "--no-progress"], capsys)
    assert "summary.json" in line and words in line, line


def test_a_time_offset_far_off_is_one_line(sim, capsys):
    (sim / "flight.yaml").write_text("time_offset: -19.9\n")
    code = main(["smooth", str(sim), "--no-progress", "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code in (0, 1) and not any("Traceback" in e for e in err), err
    if code == 1:
        assert len(err) == 1 and err[0].startswith("fgloc: error: "), err


def test_an_image_replaced_by_another_of_the_same_size_makes_outputs_stale(flight):
    from fgloc.runs import input_fingerprint

    (flight / "images").mkdir()
    img = flight / "images" / "a.png"
    img.write_bytes(b"\x89PNG" + b"\x00" * 100)
    before = input_fingerprint(flight)
    st = img.stat()
    img.write_bytes(b"\x89PNG" + b"\x01" * 100)                   # same name, same size, other pixels
    os.utime(img, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))     # as any copy or edit leaves it
    assert input_fingerprint(flight) != before
