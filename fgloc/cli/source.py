"""``fgloc source FLIGHT [--samples FILE] [--out FILE] [--antenna FILE]``: the test source's
pose at the receiver's samples, in the antenna's frame, with its 1 sigma (spec section 6).

Runs the batch smoother when the flight has no current run with the consecutive poses'
joint covariances (else reuses ``FLIGHT/out/smoother-batch/``), writes ``source.csv``
(default ``FLIGHT/out/source.csv``) and prints the share of samples within the 1 cm
requirement at 2 sigma.
"""
from __future__ import annotations

from pathlib import Path

from fgloc.cli import add_json_flag, emit_json, result_printer, status


def register(subparsers) -> None:
    p = subparsers.add_parser("source", help="the test source's pose at the receiver's samples (antenna measurement)",
                              description="The test source's phase centre, direction (r, theta, phi) and "
                              "polarisation angle psi in the antenna-under-test frame at every sample of "
                              "samples.csv, with 1-sigma, from the batch smoother's solution (spec section 6).")
    p.add_argument("flight", type=Path, metavar="FLIGHT", help="flight folder with antenna.yaml")
    p.add_argument("--samples", type=Path, default=None, metavar="FILE",
                   help="the receiver's sample times (default FLIGHT/samples.csv)")
    p.add_argument("--antenna", type=Path, default=None, metavar="FILE", help="default FLIGHT/antenna.yaml")
    p.add_argument("--out", type=Path, default=None, metavar="FILE", help="default FLIGHT/out/source.csv")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="YAML file with a 'smoother:' section (default: bundled configs/smoother.yaml)")
    p.add_argument("--rerun", action="store_true", help="run the smoother even when a current run exists")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.antenna.run import REQUIREMENT, REQUIREMENT_K, run_source

    say = result_printer(args)
    done = run_source(args.flight, args.samples, args.out, args.antenna, args.config,
                      progress=not args.no_progress, rerun=args.rerun, echo=status)
    s = done.summary()
    say(f"source: {s['samples']} samples, {s['in_view']} between frames that saw landmarks "
        f"({100 * s['in_view'] / max(1, s['samples']):.1f} %)")
    say(f"source: median position sigma {1000 * s['position_sigma_median']:.2f} mm; "
        f"{100 * s['share_within_requirement']:.1f} % of the samples within {100 * REQUIREMENT:g} cm at "
        f"{REQUIREMENT_K:g} sigma")
    status(f"source: wrote {done.out}")
    if args.json:
        emit_json(s)
    return 0
