"""Execute a sweep: in-process (one worker), a local process pool (default: all cores) or an
existing Dask distributed cluster (``scheduler=ADDRESS``, the ``fgloc[cluster]`` extra).

The parent process is the only writer of the results log: each job's rows are appended as
the job finishes, so an interruption loses at most the jobs in flight, which a restart
re-runs (their keys are not in the log).  Rows do not depend on where a job ran.

One sweep at a time per output folder: :func:`sweep_lock` holds an exclusive ``flock`` on
``OUT/.lock`` while it runs (the kernel releases it when the process dies, however it dies),
so a second sweep on the same folder refuses with one line.  Local workers die with the
sweep: each asks the kernel for SIGKILL when its parent goes (Linux ``PR_SET_PDEATHSIG``;
the pool's fork server exits when the sweep does) and also watches the sweep's pid.  At most
a few jobs per worker are queued at a time, so a large plan starts at once.
"""
from __future__ import annotations

import contextlib
import os
import re
import signal
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterator

from tqdm import tqdm

from fgloc.errors import FglocError
from fgloc.workers import die_with_parent
from fgloc.sweep.job import run_job
from fgloc.sweep.results import RESULTS_NAME, ResultsLog
from fgloc.sweep.spec import Job, SweepPlan

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")


@dataclass
class SweepRun:
    """What :func:`run_sweep` did: ``total`` runs in the plan, ``skipped`` already in the log,
    ``executed`` now, ``failed`` rows with status failed (all rows), ``seconds`` wall time,
    ``backend`` used, ``workers``, the results ``log`` and the output folder ``out_dir``."""

    total: int
    skipped: int
    executed: int
    failed: int
    seconds: float
    backend: str
    workers: int
    log: ResultsLog
    out_dir: Path
    outputs: dict[str, Any] = field(default_factory=dict)


def pending_jobs(plan: SweepPlan, done: set[str]) -> list[Job]:
    """The plan's jobs with the runs not yet in ``done`` (jobs with nothing left are dropped)."""
    out = []
    for job in plan.jobs:
        runs = tuple(r for r in job.runs if r.key not in done)
        if runs:
            out.append(job if len(runs) == len(job.runs) else replace(job, runs=runs))
    return out


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def _serial(jobs: list[Job]) -> Iterator[list[dict]]:
    for job in jobs:
        yield run_job(job)


LOCK_NAME = ".lock"
#: Jobs queued per local worker at any time (the rest wait in this process, unpickled).
QUEUE_PER_WORKER = 2


@contextlib.contextmanager
def sweep_lock(out_dir: Path):
    """Hold an exclusive lock on the sweep folder ``out_dir`` (``out_dir/.lock``, ``flock``);
    raise :class:`FglocError` at once when another sweep holds it.  The lock file keeps the
    holder's pid for the message; the kernel drops the lock when its holder dies."""
    import fcntl

    path = Path(out_dir) / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "?"
            raise FglocError(f"{out_dir}: another fgloc sweep (pid {holder}) is running on this folder; "
                             "wait for it to finish or use another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield path
    finally:
        os.close(fd)                                   # releases the lock


def _worker_init(parent_pid: int | None = None) -> None:   # pragma: no cover - runs in the children
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")
    # Ctrl-C reaches the whole process group: the parent stops the sweep (its finished runs are
    # logged); a worker ends quietly (SystemExit), without a KeyboardInterrupt traceback of its own
    signal.signal(signal.SIGINT, _quiet_exit)
    if parent_pid is not None:
        die_with_parent(parent_pid)


def _quiet_exit(signum, frame):                       # pragma: no cover - runs in the children
    raise SystemExit(128 + signum)


def _pool(jobs: list[Job], workers: int) -> Iterator[list[dict]]:
    import concurrent.futures as cf
    import multiprocessing as mp

    # workers forked from a fresh fork server (never from this process, which may hold tqdm /
    # GTSAM thread state) that has imported the simulator and estimators once, so a worker
    # starts in milliseconds; one BLAS thread per worker, set before the server imports numpy
    saved = {v: os.environ.get(v) for v in _THREAD_VARS}
    for v in _THREAD_VARS:
        os.environ.setdefault(v, "1")
    try:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["fgloc.sweep.job", "fgloc.sim", "fgloc.graph", "ukf_baseline",
                                    "fgloc.evaluation.metrics"])
        ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                    initargs=(os.getpid(),))
        finished = False
        try:
            queue = iter(jobs)
            running = set()
            for job in queue:                          # a bounded window of queued jobs
                running.add(ex.submit(run_job, job))
                if len(running) >= QUEUE_PER_WORKER * workers:
                    break
            while running:
                done, running = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
                    nxt = next(queue, None)
                    if nxt is not None:
                        running.add(ex.submit(run_job, nxt))
            finished = True
        finally:
            # interrupted: drop the queued jobs and return at once (the jobs in flight are lost and
            # re-run on restart; their keys are not in the log)
            ex.shutdown(wait=finished, cancel_futures=True)
    finally:
        for v, old in saved.items():
            if old is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = old


#: How long a connection to a Dask scheduler may take (Dask's time text).
CONNECT_TIMEOUT = "10s"
_ADDRESS = re.compile(r"(?:(?:tcp|tls|ws|wss|ucx)://)?(?:\[[0-9A-Fa-f:]+\]|[A-Za-z0-9.-]+):\d{1,5}")


def check_scheduler_address(address: str) -> str:
    """``address`` when it is a Dask scheduler address (``[tcp://]host:port``); else the one-line
    FglocError, before any connection is tried."""
    m = _ADDRESS.fullmatch(str(address).strip())
    if not m or not 0 < int(str(address).rsplit(":", 1)[1]) < 65536:
        raise FglocError(f"--scheduler: expected a Dask scheduler address such as tcp://host:8786, got {address!r}")
    return address


def _dask(jobs: list[Job], scheduler) -> Iterator[list[dict]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise FglocError("--scheduler needs dask.distributed: pip install 'fgloc[cluster]'") from None
    own = isinstance(scheduler, str)
    if own:
        check_scheduler_address(scheduler)
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT) if own else scheduler
    except Exception as exc:     # the network's answer, whatever it is (refused, timed out, not Dask)
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:120]
        raise FglocError(f"cannot connect to the Dask scheduler at {scheduler}: {type(exc).__name__}: {first}") from None
    try:
        futures = [client.submit(run_job, job, key=f"fgloc-sweep-{job.key}-{len(job.runs)}", pure=False)
                   for job in jobs]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)
    finally:
        if own:
            client.close()


def run_sweep(plan: SweepPlan, out_dir: str | Path, workers: int | None = None, scheduler=None,
              progress: bool = True, on_row: Callable[[dict], None] | None = None,
              report: bool = True) -> SweepRun:
    """Run every run of ``plan`` not yet in ``out_dir/results.jsonl`` and, when all are
    done, write the aggregated table, plots and summary (:func:`fgloc.sweep.summary.write_report`).

    Parameters
    ----------
    plan : SweepPlan from :func:`fgloc.sweep.spec.load_sweep`
    out_dir : output folder (created); ``results.jsonl`` there is resumed
    workers : local worker processes (default: all cores); 1 runs in this process
    scheduler : a Dask scheduler address (``tcp://host:8786``) or a ``distributed.Client``;
        when given, the jobs run on that cluster and ``workers`` is ignored
    progress : tqdm bar with ETA on stderr (runs, counting those already logged)
    on_row : called with each row after it is logged
    report : write the report when the plan is complete
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with sweep_lock(out_dir):
        return _run_locked(plan, out_dir, workers, scheduler, progress, on_row, report)


def _run_locked(plan, out_dir, workers, scheduler, progress, on_row, report) -> SweepRun:
    log = ResultsLog(out_dir / RESULTS_NAME).load()
    keys = plan.keys
    done = log.keys & set(keys)
    jobs = pending_jobs(plan, done)
    if scheduler is not None:
        backend, n_workers, stream = "dask", 0, (lambda: _dask(jobs, scheduler))
    else:
        n_workers = default_workers() if workers is None else int(workers)
        if n_workers < 1:
            raise FglocError(f"--workers: expected an integer >= 1, got {workers}")
        n_workers = min(n_workers, max(1, len(jobs)))
        backend = "serial" if n_workers == 1 else "process-pool"
        stream = (lambda: _serial(jobs)) if n_workers == 1 else (lambda: _pool(jobs, n_workers))
    t0 = time.perf_counter()
    executed = 0
    bar = tqdm(total=len(keys), initial=len(done), unit="run", desc=f"sweep {plan.config.name}",
               disable=(not progress) or None, dynamic_ncols=True, smoothing=0.1)
    try:
        if jobs:
            for rows in stream():
                for row in rows:
                    log.append(row)
                    executed += 1
                    bar.update(1)
                    if on_row is not None:
                        on_row(row)
    finally:
        bar.close()
    seconds = time.perf_counter() - t0
    rows = log.ordered(keys)
    run = SweepRun(total=len(keys), skipped=len(done), executed=executed,
                   failed=sum(r.get("status") != "ok" for r in rows), seconds=seconds, backend=backend,
                   workers=n_workers, log=log, out_dir=out_dir)
    if report and len(rows) == len(keys):
        from fgloc.sweep.summary import write_report
        run.outputs = write_report(plan, rows, out_dir)
    return run
