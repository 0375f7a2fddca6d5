"""``fgloc ukf FLIGHT/ [--out DIR] [--config FILE]``: the thesis UKF on a flight folder.

Writes the spec's outputs (section 4) into ``FLIGHT/out/ukf/`` by default, with the
thesis's figures (xy.png, altitude.png); with groundtruth.csv, prints the thesis's Table 6.2,
adds the errors to summary.json and plots them (errors_ukf.png).
"""
from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("ukf", help="run the thesis's reference UKF on a flight folder",
                              description="Run the thesis's reference UKF (thesis chapter 6) on a flight folder and "
                              "write trajectory.tum, trajectory.csv, summary.json and figures.")
    p.add_argument("flight", type=Path, metavar="FLIGHT", help="flight folder (flight-format spec)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default FLIGHT/out/ukf/)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="YAML file with a 'ukf:' section (default: bundled configs/thesis_sim.yaml)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.evaluation.table import format_table
    from fgloc.runs import run_on_flight
    from ukf_baseline import load_ukf_config, run_ukf

    config = load_ukf_config(args.config)
    done = run_on_flight(args.flight, lambda flight: run_ukf(flight, config, progress=not args.no_progress),
                         out_dir=args.out, progress=not args.no_progress, plots=not args.no_plots,
                         on_detect=lambda report: print(f"ukf: {report.one_line()}"))
    traj, summary, info = done.trajectory, done.summary, done.trajectory.info
    print(f"ukf: {summary['frames']} frames ({summary['frames_with_landmarks']} with landmarks), "
          f"started at frame {info['start_frame']} (t = {info['start_time']:.2f} s), "
          f"{info['updates']} landmark updates, O_LA = {traj.o_la:.5f} +- {traj.o_la_sigma:.5f} rad")
    if info["unknown_landmark_rows"]:
        print(f"ukf: skipped {info['unknown_landmark_rows']} detections of ids {info['unknown_landmark_ids']} "
              f"absent from landmarks.yaml")
    if done.accuracy is not None:
        print(format_table({"ukf": done.accuracy}))
    print(f"ukf: wrote {done.out_dir}/")
    return 0
