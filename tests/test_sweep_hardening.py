"""Sweeps that users can break: two sweeps on one folder, a killed parent, a plan too large
to run, a name that points outside the working folder -- each one line, nothing left behind."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fgloc.cli import main
from fgloc.sweep.runner import sweep_lock
from tests.processes import alive, children


def _one_line(argv, capsys) -> str:
    t0 = time.monotonic()
    assert main(argv) == 1, argv
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("fgloc: error: ") and sum(e.startswith("fgloc: error") for e in err) == 1, err
    assert time.monotonic() - t0 < 60
    return err[-1]


def test_a_second_sweep_on_the_same_folder_refuses(tmp_path, capsys):
    out = tmp_path / "sweep"
    out.mkdir()
    with sweep_lock(out):                               # as a running sweep holds it
        line = _one_line(["sweep", "sweep_tiny", "--out", str(out), "--workers", "1"], capsys)
        assert str(out) in line and f"another fgloc sweep (pid {os.getpid()})" in line
        line = _one_line(["sweep", "sweep_tiny", "--out", str(out), "--report-only"], capsys)
        assert "no rows of this sweep" in line          # nothing logged: refused before locking
    assert not (out / "results.jsonl").exists()          # the refused sweep ran nothing
    with sweep_lock(out):                                # released with its holder
        pass


def test_a_plan_too_large_is_refused_at_once(tmp_path, capsys):
    line = _one_line(["sweep", "sweep_tiny", "--seeds", "100000", "--out", str(tmp_path / "o")], capsys)
    assert "2 cells x 2 estimators x 100000 seeds = 400000 runs, more than the 100000" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["../escaped", "a/b", "/abs", "..", ""])
def test_a_sweep_name_cannot_leave_the_output_folder(tmp_path, capsys, monkeypatch, name):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(f"sweep:\n  name: {name!r}\n  seeds: 1\n  fixed: {{duration: 14.0}}\n")
    monkeypatch.chdir(tmp_path)
    line = _one_line(["sweep", str(cfg), "--workers", "1"], capsys)
    assert "sweep.name: expected a plain name" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


def test_a_dotted_parameter_must_be_a_key_path(tmp_path, capsys):
    cfg = tmp_path / "s.yaml"
    cfg.write_text("sweep:\n  name: ok\n  seeds: 1\n  grid: {'simulation.x/../../y': [1, 2]}\n")
    line = _one_line(["sweep", str(cfg), "--workers", "1", "--out", str(tmp_path / "o")], capsys)
    assert "unknown sweep parameter" in line


def test_bad_counts_on_the_command_line(tmp_path, capsys):
    assert "--seeds: expected an integer >= 1" in _one_line(["sweep", "sweep_tiny", "--seeds", "0"], capsys)
    assert "--workers: expected an integer >= 1" in _one_line(["sweep", "sweep_tiny", "--workers", "-2"], capsys)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process tree from /proc")
def test_workers_die_with_a_killed_parent(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "fgloc", "sweep", "sweep_tiny", "--seeds", "40", "--workers", "2",
                             "--out", str(tmp_path / "o")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=env)
    try:
        workers: list[int] = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(workers) < 2:          # the fork server's children
            workers = [w for c in children(proc.pid) for w in children(c)]
            time.sleep(0.2)
        assert len(workers) >= 2, "the sweep never started its workers"
        time.sleep(1.0)
        os.kill(proc.pid, signal.SIGKILL)                                 # the parent only
        proc.wait(timeout=30)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(alive(w) for w in workers):
            time.sleep(0.2)
        assert not [w for w in workers if alive(w)], "workers outlived their sweep"
    finally:
        if proc.poll() is None:
            proc.kill()
