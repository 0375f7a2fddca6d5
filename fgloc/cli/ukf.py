"""``fgloc ukf FLIGHT/ [--out DIR] [--config FILE] [--gate] [--gate-threshold D2] [--json]``: the thesis UKF on a
flight folder.

Writes the spec's outputs (section 4) into ``FLIGHT/out/ukf/`` by default, with the
thesis's figures (xy.png, altitude.png); with groundtruth.csv, prints the thesis's Table 6.2,
adds the errors to summary.json and plots them (errors_ukf.png).  The filter is the thesis's
(no outlier gate) unless ``--gate`` or the config's ``innovation_gate`` says otherwise; it
warns (stderr and summary.json ``warnings``) when its innovations are inconsistent.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from fgloc.cli import add_json_flag, emit_json, finite_float, result_printer, status

#: ``--gate`` without a value: chi2(3) at 99.9 %.
DEFAULT_GATE = 16.27


def register(subparsers) -> None:
    p = subparsers.add_parser("ukf", help="run the thesis's reference UKF on a flight folder",
                              description="Run the thesis's reference UKF (thesis chapter 6) on a flight folder and "
                              "write trajectory.tum, trajectory.csv, summary.json and figures.")
    p.add_argument("flight", type=Path, metavar="FLIGHT", help="flight folder (flight-format spec)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default FLIGHT/out/ukf/)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="YAML file with a 'ukf:' section, or a preset: thesis_as_stated (default, the bundled "
                        "configs/thesis_sim.yaml) or thesis_as_implemented")
    p.add_argument("--gate", action="store_true",
                   help="chi-square innovation gate: skip landmark updates whose squared Mahalanobis distance "
                        "exceeds the threshold (the config's innovation_gate, else "
                        f"{DEFAULT_GATE} = chi2(3) at 99.9 %%); counted in summary.json (updates_gated)")
    p.add_argument("--gate-threshold", type=finite_float("--gate-threshold"), default=None, metavar="D2",
                   help="the gate's threshold (implies --gate)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.errors import FglocError
    from fgloc.evaluation.table import format_table
    from fgloc.flight import read_summary
    from fgloc.runs import run_on_flight
    from ukf_baseline import load_ukf_config, run_ukf

    config = load_ukf_config(args.config)
    if args.gate_threshold is not None:
        if not (math.isfinite(args.gate_threshold) and args.gate_threshold > 0):
            raise FglocError(f"--gate-threshold: expected a positive squared Mahalanobis distance, "
                             f"got {args.gate_threshold}")
        config = dataclasses.replace(config, innovation_gate=args.gate_threshold)
    elif args.gate and config.innovation_gate is None:
        config = dataclasses.replace(config, innovation_gate=DEFAULT_GATE)
    say = result_printer(args)
    done = run_on_flight(args.flight, lambda flight: run_ukf(flight, config, progress=not args.no_progress),
                         out_dir=args.out, progress=not args.no_progress, plots=not args.no_plots,
                         on_detect=lambda report: status(f"ukf: {report.one_line()}"))
    traj, summary, info = done.trajectory, done.summary, done.trajectory.info
    say(f"ukf: {summary['frames']} frames ({summary['frames_with_landmarks']} with landmarks), "
        f"started at frame {info['start_frame']} (t = {info['start_time']:.2f} s), "
        f"{info['updates']} landmark updates, O_LA = {traj.o_la:.5f} +- {traj.o_la_sigma:.5f} rad")
    if config.innovation_gate is not None:
        say(f"ukf: innovation gate {config.innovation_gate:g}: {info['updates_gated']} of "
            f"{info['updates'] + info['updates_gated']} landmark updates skipped")
    if info["thesis_defects"] or config.velocity == "frame":
        named = info["thesis_defects"] + (["velocity: frame"] if config.velocity == "frame" else [])
        say(f"ukf: thesis defects switched on: {', '.join(named)}")
    if info.unknown_id_detections:
        status(f"ukf: skipped {info.unknown_id_detections} detections of ids {info.unknown_ids} "
               f"absent from landmarks.yaml")
    for line in info.warnings:
        status(f"fgloc: warning: {line}")
    if done.accuracy is not None:
        say(format_table({"ukf": done.accuracy}))
    status(f"ukf: wrote {done.out_dir}/")
    if args.json:
        emit_json(read_summary(done.out_dir / "summary.json"))
    return 0
