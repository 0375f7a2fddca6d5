"""``fgloc report FLIGHT/``: the UKF and the smoother side by side in a self-contained HTML report."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fgloc.cli import status


def register(subparsers) -> None:
    from fgloc.report import MEASUREMENT_MODELS, SMOOTHER_MODES
    p = subparsers.add_parser(
        "report", help="HTML report: UKF vs smoother, thesis figures, metrics.csv/json",
        description="Run (or reuse FLIGHT/out/<estimator>/) the thesis UKF and the smoother (each mode and "
                    "measurement model asked for) and write report.html (figures embedded, opens offline), "
                    "the PNGs, metrics.csv and metrics.json.")
    p.add_argument("flight", type=Path, metavar="FLIGHT", help="flight folder (flight-format spec)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default FLIGHT/out/report/)")
    p.add_argument("--runs", type=int, default=0, metavar="N",
                   help="Monte Carlo over N simulated flights (simulated flights / --sim-config only)")
    p.add_argument("--modes", nargs="+", default=list(MEASUREMENT_MODELS), choices=MEASUREMENT_MODELS,
                   metavar="MODEL", help=f"smoother measurement models (default: {' '.join(MEASUREMENT_MODELS)})")
    p.add_argument("--smoother", nargs="*", default=list(SMOOTHER_MODES), choices=SMOOTHER_MODES, metavar="MODE",
                   help=f"smoother modes (default: {' '.join(SMOOTHER_MODES)}; none: UKF only)")
    p.add_argument("--no-ukf", action="store_true", help="leave the UKF out")
    p.add_argument("--rerun", action="store_true", help="run every estimator even if FLIGHT/out/<name>/ exists")
    p.add_argument("--sim-config", default=None, metavar="FILE", help="simulation YAML for --runs")
    p.add_argument("--ukf-config", default=None, metavar="FILE", help="YAML with a 'ukf:' section")
    p.add_argument("--smoother-config", default=None, metavar="FILE", help="YAML with a 'smoother:' section")
    p.add_argument("--config", default=None, metavar="FILE", help="evaluation YAML (default: evaluation.yaml)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fgloc.errors import FglocError
    from fgloc.report import build_report
    from fgloc.evaluation.settings import load_evaluation_config
    if args.runs < 0:
        raise FglocError(f"--runs must be >= 0, got {args.runs}")
    result = build_report(args.flight, args.out, runs=args.runs, models=args.modes, smoother_modes=args.smoother,
                          ukf=not args.no_ukf, rerun=args.rerun, config=load_evaluation_config(args.config),
                          sim_config=args.sim_config, ukf_config=args.ukf_config,
                          smoother_config=args.smoother_config, progress=not args.no_progress,
                          echo=lambda s: print(s, file=sys.stderr))
    for name, reason in result.skipped.items():
        print(f"report: skipped {name}: {reason}", file=sys.stderr)
    status(f"report: wrote {result.html_path} ({len(result.figures)} figures), "
          f"{result.out_dir / 'metrics.csv'}, {result.out_dir / 'metrics.json'}")
    return 0
