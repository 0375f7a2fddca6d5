"""``fgloc demo [--out DIR] [--seed N] [--ladder-seeds N]``: simulate the thesis flight, run
the estimators and print the thesis's Table 6.2 beside its own figures, then the ladder from
the thesis as stated to fgloc's default on a real flight (fgloc.ladder)."""
from __future__ import annotations

import sys
from pathlib import Path

from fgloc.cli import status


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="simulate the thesis flight, run the estimators, print Table 6.2",
                              description=__doc__.split(": ", 1)[1].replace("\n", " "))
    p.add_argument("--out", type=Path, default=Path("fgloc-demo"), metavar="DIR",
                   help="folder for the simulated flight and the outputs (default ./fgloc-demo/)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="simulation seed (default 0)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="YAML with 'simulation:' and 'ukf:' sections (default: bundled configs/thesis_sim.yaml)")
    p.add_argument("--ladder-seeds", type=int, default=3, metavar="N",
                   help="seeds of the ladder (thesis as stated, as implemented, real flight, fgloc; default 3, 0: none)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.runs import run_demo

    result = run_demo(args.out, seed=args.seed, config=args.config, progress=not args.no_progress,
                      plots=not args.no_plots, echo=lambda s: print(s, file=sys.stderr),
                      ladder_seeds=args.ladder_seeds)
    print(result.table)
    for name, why in result.skipped.items():
        status(f"demo: {name}: skipped: {why}")
    status(f"demo: wrote {result.flight_dir}/ (outputs in out/<estimator>/, table in {result.summary_path}"
          + (f", figures in {result.flight_dir / 'plots'}/)" if result.plots else ")"))
    return 0 if result.accuracy else 1
