"""User errors through every estimator command: one line on stderr naming the file (and the
line or key), exit status 1, never a traceback.

The flight folders are written by hand (tests/foreign_flight.py), then broken the way users
break them: a missing camera.yaml, NaN in telemetry.csv, telemetry time going backwards, a
corrupt telemetry.tlog instead of the CSV; and output paths that cannot be created."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from fgloc.cli import main
from tests.foreign_flight import write_foreign_flight


def _telemetry_lines(root):
    return (root / "telemetry.csv").read_bytes().decode().split("\r\n")


def _set_cell(root, line_no, column, value):
    lines = _telemetry_lines(root)
    head = lines[0].split(",")
    cells = lines[line_no - 1].split(",")
    cells[head.index(column)] = value
    lines[line_no - 1] = ",".join(cells)
    (root / "telemetry.csv").write_bytes("\r\n".join(lines).encode())


def _swap_rows(root, a, b):
    lines = _telemetry_lines(root)
    lines[a - 1], lines[b - 1] = lines[b - 1], lines[a - 1]
    (root / "telemetry.csv").write_bytes("\r\n".join(lines).encode())


def _corrupt_tlog(root):
    (root / "telemetry.csv").unlink()
    (root / "telemetry.tlog").write_bytes(bytes(range(256)) * 12)


BREAKS = {
    "missing camera.yaml": (lambda r: (r / "camera.yaml").unlink(), ["camera.yaml", "not found"]),
    "NaN in telemetry": (lambda r: _set_cell(r, 5, "vn", "NaN"), ["telemetry.csv", "line 5", "'vn'", "finite"]),
    "time going backwards": (lambda r: _swap_rows(r, 7, 8), ["telemetry.csv", "line 8", "increasing"]),
    "corrupt tlog": (_corrupt_tlog, ["telemetry.tlog", "no MAVLink messages"]),
}


@pytest.fixture(scope="module")
def clean_flight(tmp_path_factory):
    root = tmp_path_factory.mktemp("foreign") / "flight"
    write_foreign_flight(root, n_frames=6)
    return root


@pytest.mark.parametrize("command", ["check", "ukf", "smooth", "report"])
@pytest.mark.parametrize("case", sorted(BREAKS))
def test_broken_flight_is_one_line_and_status_1(clean_flight, tmp_path, capsys, case, command):
    import shutil
    root = tmp_path / "flight"
    shutil.copytree(clean_flight, root)
    breaker, words = BREAKS[case]
    breaker(root)
    argv = [command, str(root)] + ([] if command == "check" else ["--no-progress"])
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("fgloc: error: ") and sum(e.startswith("fgloc: error") for e in err) == 1
    for w in words:
        assert w in err[-1], (w, err[-1])


def test_outputs_that_cannot_be_written(clean_flight, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    # simulate into an existing file, the UKF's --out onto a file, an import below a file
    for argv in (["simulate", str(blocker)],
                 ["ukf", str(clean_flight), "--out", str(blocker), "--no-progress"],
                 ["evaluate", str(clean_flight / "groundtruth.csv"), str(clean_flight / "groundtruth.csv"),
                  "--out", str(blocker / "sub")]):
        assert main(argv) == 1, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("fgloc: error: ") and str(blocker) in err[0], err
    assert blocker.read_text() == "x"                     # nothing clobbered


def test_console_script_prints_no_traceback(clean_flight, tmp_path):
    import shutil
    root = tmp_path / "flight"
    shutil.copytree(clean_flight, root)
    _swap_rows(root, 4, 5)
    env = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, "-m", "fgloc", "ukf", str(root), "--no-progress"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and "telemetry.csv: line 5" in r.stderr


def _subcommands(parser, prefix=()):
    """Every (nested) sub-command path of an argparse parser."""
    import argparse
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield prefix + (name,)
                yield from _subcommands(sub, prefix + (name,))


def test_help_works_for_every_subcommand(capsys):
    from fgloc.cli import build_parser
    paths = list(_subcommands(build_parser()))
    names = {p[0] for p in paths}
    assert {"simulate", "ukf", "demo", "evaluate", "report", "import-telemetry", "check", "smooth"} <= names
    for path in paths:
        with pytest.raises(SystemExit) as exc:
            main([*path, "--help"])
        assert exc.value.code == 0, path
        out = capsys.readouterr().out
        assert out.startswith(f"usage: fgloc {' '.join(path)}") and "options:" in out, path
