"""Running sweeps: the same rows in-process, in a process pool and on a Dask LocalCluster;
resuming after an exception and after a SIGKILL; placement error raises the error."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fgloc.config import from_mapping
from fgloc.sweep import SweepConfig, aggregate, expand, load_sweep, run_sweep
from fgloc.sweep.results import RESULTS_NAME, ResultsLog

from fgloc.sweep.job import TIMING_COLUMNS as TIMING


def _strip(rows):
    return {r["key"]: {k: v for k, v in r.items() if k not in TIMING} for r in rows}


@pytest.fixture(scope="module")
def tiny_plan():
    return load_sweep("sweep_tiny")


@pytest.fixture(scope="module")
def serial_rows(tiny_plan, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    res = run_sweep(tiny_plan, out, workers=1, progress=False)
    assert res.executed == len(tiny_plan.keys) == 8 and res.failed == 0
    return res.log.ordered(tiny_plan.keys), out


def test_serial_sweep_writes_rows_and_report(tiny_plan, serial_rows):
    rows, out = serial_rows
    for r in rows:
        assert r["status"] == "ok"
        assert 0 < r["rmse_3d"] < 0.1 and r["frames_with_landmarks"] > 0 and r["runtime_s"] > 0
        # the 3-D RMSE is the root of the per-axis mean squares
        assert r["rmse_3d"] == pytest.approx(np.sqrt(r["rmse_x"] ** 2 + r["rmse_y"] ** 2 + r["rmse_z"] ** 2))
    for name in ("table.csv", "results.csv", "summary.md", "headlines.json"):
        assert (out / name).is_file()
    assert (out / "plots" / "rmse_3d_vs_placement_sigma.png").stat().st_size > 1000
    heads = json.loads((out / "headlines.json").read_text())
    assert {h["estimator"] for h in heads} == {"ukf", "smoother-batch"}
    # the headline is computed from the rows: re-derive one from the aggregated means
    cells = aggregate(rows, tiny_plan.swept)
    for h in heads:
        means = [c.mean["rmse_3d"] for c in cells if c.estimator == h["estimator"]]
        assert h["means"] == pytest.approx(means)
        if h["status"] == "crossed":
            m0, m1 = means
            assert h["value"] == pytest.approx(0.002 * (0.01 - m0) / (m1 - m0))
    assert "## Headline answers" in (out / "summary.md").read_text()


@pytest.mark.slow
def test_dask_and_process_pool_give_identical_rows(tiny_plan, serial_rows, tmp_path):
    import distributed
    rows, _ = serial_rows
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                                  host="127.0.0.1", protocol="tcp") as cluster:
        res = run_sweep(tiny_plan, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False,
                        report=False)
    assert res.backend == "dask" and res.executed == 8
    assert _strip(res.log.ordered(tiny_plan.keys)) == _strip(rows)
    res = run_sweep(tiny_plan, tmp_path / "pool", workers=2, progress=False, report=False)
    assert res.backend == "process-pool" and res.executed == 8
    assert _strip(res.log.ordered(tiny_plan.keys)) == _strip(rows)


def test_resume_after_an_exception_runs_each_run_once(tiny_plan, serial_rows, tmp_path):
    seen = []

    def boom(row):
        seen.append(row["key"])
        if len(seen) == 3:
            raise KeyboardInterrupt          # e.g. Ctrl-C half way

    with pytest.raises(KeyboardInterrupt):
        run_sweep(tiny_plan, tmp_path, workers=1, progress=False, on_row=boom)
    assert len(ResultsLog(tmp_path / RESULTS_NAME).load().keys) == 3
    res = run_sweep(tiny_plan, tmp_path, workers=1, progress=False, report=False)
    assert (res.skipped, res.executed) == (3, 5)
    lines = [json.loads(s)["key"] for s in (tmp_path / RESULTS_NAME).read_text().splitlines()]
    assert sorted(lines) == sorted(tiny_plan.keys)          # every run exactly once
    assert _strip(res.log.ordered(tiny_plan.keys)) == _strip(serial_rows[0])
    again = run_sweep(tiny_plan, tmp_path, workers=1, progress=False, report=False)
    assert again.executed == 0 and again.skipped == 8


@pytest.mark.slow
def test_resume_after_sigkill_runs_each_run_once(tiny_plan, serial_rows, tmp_path):
    out = tmp_path / "killed"
    log = out / RESULTS_NAME
    cmd = [sys.executable, "-m", "fgloc", "sweep", "sweep_tiny", "--workers", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if log.exists() and len(log.read_text().splitlines()) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    k = len(ResultsLog(log).load().keys)
    assert 2 <= k < 8
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{8 - k} runs executed, {k} already logged" in done.stdout
    keys = [json.loads(s)["key"] for s in log.read_text().splitlines()]
    assert sorted(keys) == sorted(tiny_plan.keys)
    assert _strip(ResultsLog(log).load().ordered(tiny_plan.keys)) == _strip(serial_rows[0])


@pytest.mark.slow
def test_placement_error_raises_the_error_on_average(tmp_path):
    cfg = from_mapping(SweepConfig, {
        "name": "mono", "seeds": 3, "estimators": ["ukf", "smoother-batch"], "fixed": {"duration": 14.0},
        "grid": {"placement_sigma": [0.0, 0.001, 0.004]}}, "sweep")
    plan = expand(cfg)
    res = run_sweep(plan, tmp_path, workers=1, progress=False, report=False)
    assert res.failed == 0
    cells = aggregate(res.log.ordered(plan.keys), plan.swept)
    for est in ("ukf", "smoother-batch"):
        means = [c.mean["rmse_3d"] for c in sorted((c for c in cells if c.estimator == est),
                                                    key=lambda c: c.params["placement_sigma"])]
        if est == "ukf":
            assert means[0] < means[1] < means[2], (est, means)
        else:   # the smoother refines the map (placement_sigma declared): 1 mm is within its noise
            assert max(means[0], means[1]) < means[2] and means[1] < 1.05 * means[0], (est, means)


def test_cli_errors_are_one_line(tmp_path, capsys):
    from fgloc.cli import main
    bad = tmp_path / "s.yaml"
    bad.write_text("sweep:\n  name: x\n  grid: {altitude: [-1.0]}\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "trajectory.altitude" in err
    assert main(["sweep", "sweep_tiny", "--report-only", "--out", str(tmp_path / "none")]) == 1
    assert "no rows of this sweep" in capsys.readouterr().err


@pytest.mark.slow
def test_interrupting_the_process_pool_then_resuming(tiny_plan, serial_rows, tmp_path):
    def stop(row):
        raise KeyboardInterrupt

    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(tiny_plan, tmp_path, workers=2, progress=False, on_row=stop)
    assert time.monotonic() - t0 < 60
    assert len(ResultsLog(tmp_path / RESULTS_NAME).load().keys) == 1
    res = run_sweep(tiny_plan, tmp_path, workers=2, progress=False, report=False)
    assert (res.skipped, res.executed) == (1, 7)
    assert _strip(res.log.ordered(tiny_plan.keys)) == _strip(serial_rows[0])


def test_fixed_lag_runs_are_the_fixed_lag_smoother(tmp_path):
    """The third estimator goes through a sweep too: its rows are scored, and they
    are not the batch smoother's (each frame's estimate when it leaves a 1 s window)."""
    from fgloc.sweep import run_job
    cfg = from_mapping(SweepConfig, {"name": "lag", "seeds": 1, "estimators": ["smoother-batch", "smoother-fixed-lag"],
                                     "fixed": {"duration": 14.0, "lag": 1.0}}, "sweep")
    (job,) = expand(cfg).jobs
    assert job.runs[1].estimator_config["fixed_lag"]["lag"] == 1.0
    batch, lag = run_job(job)
    assert (batch["estimator"], lag["estimator"]) == ("smoother-batch", "smoother-fixed-lag")
    assert batch["status"] == lag["status"] == "ok"
    assert 0 < lag["rmse_3d"] < 0.1 and lag["frames"] == batch["frames"]
    assert lag["rmse_3d"] != batch["rmse_3d"]
