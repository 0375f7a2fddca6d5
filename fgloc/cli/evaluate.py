"""``fgloc evaluate REF EST``: absolute trajectory error of an estimate against a reference."""
from __future__ import annotations

import argparse

from fgloc.cli import add_json_flag, emit_json, result_printer, status


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate", help="APE/RPE of an estimate against a reference (as evo_ape)",
        description="Compare EST with REF (reference first, as evo_ape). Files: TUM (t x y z qx qy qz qw), "
                    "EuRoC ground truth CSV, or the flight spec's groundtruth.csv / trajectory.csv. "
                    "Prints the table; with --out writes evaluation.json and ape.png.")
    p.add_argument("ref", help="reference pose file")
    p.add_argument("est", help="estimated pose file")
    p.add_argument("--align", choices=("none", "se3", "sim3", "yaw"), default=None,
                   help="align EST to REF first: Umeyama SE(3)/Sim(3), or yaw + translation "
                        "(default from configs/evaluation.yaml: none)")
    p.add_argument("--max-dt", type=float, default=None, metavar="S",
                   help="largest time difference of an associated pair, seconds (default 0.01, as evo)")
    p.add_argument("--offset", type=float, default=0.0, metavar="S", help="seconds added to EST's times")
    p.add_argument("--out", default=None, metavar="DIR", help="folder for evaluation.json and ape.png")
    p.add_argument("--frames", choices=("with-landmarks", "all"), default="with-landmarks",
                   help="the frames the APE is over: with landmarks in view (default: what the flight measures; "
                        "known when EST is an estimator's trajectory.csv, or its trajectory.tum beside one) "
                        "or all of them; the other figure is printed beside it")
    p.add_argument("--config", default=None, help="evaluation YAML (default: bundled evaluation.yaml)")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fgloc.evaluation.compare import compare_files
    from fgloc.evaluation.settings import load_evaluation_config
    result = compare_files(args.ref, args.est, align=args.align, max_dt=args.max_dt, out_dir=args.out,
                           config=load_evaluation_config(args.config), offset=args.offset,
                           frames=args.frames)
    result_printer(args)(result.table())
    if args.out:
        status(f"evaluate: wrote {args.out}/evaluation.json and {args.out}/ape.png")
    if args.json:
        emit_json(result.summary)
    return 0
