"""Sweep throughput with 1 and 2 local workers (target: 2 workers >= 1.8x 1).

Runs the same plan (default: configs/sweep_tiny.yaml with --seeds 60, i.e. 120 simulated
flights, 240 estimator runs) into fresh temporary folders, once in-process (1 worker) and once
on a 2-process pool, and prints for each

- the overall rate, runs / wall time, pool start-up included (what a short sweep sees), and
- the steady-state rate, runs per second after the first job of every worker has come back
  (what a long sweep of thousands of runs sees: start-up is paid once), and
- the CPU the jobs obtained (CPU seconds inside the jobs / wall seconds): 1 and
  2 cores on an idle machine; less means other processes took the cores, and the speed-up can
  be no better than the ratio of the two.

The machine may be shared with other work: the load average is printed before and after;
read the figures with it in mind.

    python evaluation/bench_sweep_throughput.py [--config sweep_tiny] [--seeds 60]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

from fgloc.sweep import load_sweep, run_sweep
from fgloc.sweep.job import TIMING_COLUMNS


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="sweep_tiny")
    ap.add_argument("--seeds", type=int, default=60)
    args = ap.parse_args()
    plan = load_sweep(args.config, seeds=args.seeds)
    n = len(plan.keys)
    job_of = {r.key: j.key for j in plan.jobs for r in j.runs}
    print(f"plan {plan.config.name}: {len(plan.jobs)} flights, {n} runs; load average before: "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; cores: {os.cpu_count()}")
    overall, steady, rows, per_cpu = {}, {}, {}, {}
    for workers in (1, 2):
        stamps: list[tuple[float, str]] = []
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = run_sweep(plan, tmp, workers=workers, progress=False, report=False,
                            on_row=lambda r: stamps.append((time.perf_counter(), job_of[r["key"]])))
            dt = time.perf_counter() - t0
            assert res.executed == n
            logged = res.log.ordered(plan.keys)
            # CPU seconds spent in the jobs (each flight's simulation once, plus every estimator)
            sims = {job_of[r["key"]]: r["sim_cpu_s"] for r in logged}
            cpu = sum(r["cpu_s"] for r in logged) + sum(sims.values())
            rows[workers] = {r["key"]: {k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in logged}
        # steady state: from the moment the first `workers` jobs are back to the end
        first_jobs, t_start = [], None
        for t, job in stamps:
            if job not in first_jobs:
                first_jobs.append(job)
                if len(first_jobs) == workers + 1:
                    break
            t_start = t
        later = [t for t, job in stamps if job not in first_jobs[:workers]]
        overall[workers] = n / dt
        per_cpu[workers] = n / cpu
        steady[workers] = len(later) / (stamps[-1][0] - t_start)
        print(f"{workers} worker(s) ({res.backend}): {dt:6.1f} s wall, overall {overall[workers]:.2f} runs/s, "
              f"steady state {steady[workers]:.2f} runs/s; CPU obtained {cpu / dt:.2f} cores (ideal {workers}); "
              f"load average after: {os.getloadavg()[0]:.2f}")
    print(f"speed-up 2 vs 1 workers: steady state {steady[2] / steady[1]:.2f}x, overall "
          f"{overall[2] / overall[1]:.2f}x (target >= 1.8x); rows identical: {rows[1] == rows[2]}")
    print(f"runs per CPU-second: {per_cpu[1]:.2f} (1 worker), {per_cpu[2]:.2f} (2 workers): the pool's own "
          f"overhead; on an idle 2-core machine the speed-up would be about 2 x {per_cpu[2] / per_cpu[1]:.2f} = "
          f"{2 * per_cpu[2] / per_cpu[1]:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
