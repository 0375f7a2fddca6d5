"""``fgloc sweep CONFIG [--workers N] [--scheduler ADDRESS] [--out DIR]``: a Monte Carlo sweep
over simulation and estimator parameters, resumable, locally or on Dask; one sweep at a time
per output folder."""
from __future__ import annotations

from pathlib import Path

from fgloc.cli import status


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="Monte Carlo sweep over landmark placement, layout, camera, estimators (resumable)",
        description="Run every cell x seed of a sweep config (configs/sweep_*.yaml): simulate, estimate, score "
                    "against ground truth; one row per run in OUT/results.jsonl (a restart skips the runs "
                    "already there), then OUT/table.csv, OUT/results.csv, OUT/plots/ and OUT/summary.md.")
    p.add_argument("config", metavar="CONFIG", help="sweep YAML (a path, or a bundled name like sweep_placement)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask distributed cluster (e.g. tcp://10.0.0.5:8786)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: sweep-<name>/)")
    p.add_argument("--seeds", type=int, default=None, help="override the number of seeds per cell")
    p.add_argument("--report-only", action="store_true",
                   help="do not run anything: rebuild the report from the rows already logged")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.errors import FglocError
    from fgloc.sweep import ResultsLog, load_sweep, run_sweep, write_report
    from fgloc.sweep.results import RESULTS_NAME

    from fgloc.sweep.runner import sweep_lock

    if args.seeds is not None and args.seeds < 1:
        raise FglocError(f"--seeds: expected an integer >= 1, got {args.seeds}")
    if args.workers is not None and args.workers < 1:
        raise FglocError(f"--workers: expected an integer >= 1, got {args.workers}")
    plan = load_sweep(args.config, seeds=args.seeds, progress=True)
    out = args.out if args.out is not None else Path(f"sweep-{plan.config.name}")
    if args.report_only:
        if not (out / RESULTS_NAME).is_file():
            raise FglocError(f"{out / RESULTS_NAME}: no rows of this sweep logged yet (no such file)")
        with sweep_lock(out):
            log = ResultsLog(out / RESULTS_NAME).load()
            rows = log.checked(plan.keys)
            if not rows:
                raise FglocError(f"{out / RESULTS_NAME}: no rows of this sweep logged yet")
            outputs = write_report(plan, rows, out)
        status(f"sweep: report of {len(rows)}/{len(plan.keys)} runs -> {outputs['summary']}")
    else:
        res = run_sweep(plan, out, workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress)
        where = "dask" if res.backend == "dask" else f"{res.backend}, {res.workers} worker(s)"
        print(f"sweep {plan.config.name}: {res.executed} runs executed, {res.skipped} already logged, "
              f"{res.failed} failed ({res.seconds:.1f} s, {where}) -> {out / RESULTS_NAME}")
        outputs = res.outputs
    for a in outputs.get("headlines", []):
        print(f"  {a['sentence']}")
    if outputs.get("summary"):
        status(f"sweep: summary: {outputs['summary']}")
    return 0
