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


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) != "Z"
    except OSError:
        return False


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
    lines = (root / "frames.csv").read_text().splitlines()
    head, rows = lines[0], lines[1:]
    images = sorted((root / "images").iterdir())
    many = []
    for k in range(400):                                 # enough frames to keep two workers busy
        src = images[k % len(images)]
        name = f"copy_{k:04d}{src.suffix}"
        shutil.copy(src, root / "images" / name)
        many.append(f"{k},{0.05 * k!r},{name}")
    (root / "frames.csv").write_text("\n".join([head] + many) + "\n")
    (root / "detections.csv").unlink()
    for f in root.iterdir():
        if f.name == "groundtruth.csv":
            f.unlink()
    proc = subprocess.Popen([sys.executable, "-m", "fgloc", "detect", str(root), "--workers", "2", "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ, MPLBACKEND="Agg"))
    try:
        workers: list[int] = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(workers) < 2 and proc.poll() is None:
            workers = [w for c in _children(proc.pid) for w in [c] + _children(c)]
            time.sleep(0.1)
        assert len(workers) >= 2, "detection never started its workers"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.2)
        assert not [w for w in workers if _alive(w)], "detection workers outlived their parent"
    finally:
        if proc.poll() is None:
            proc.kill()
