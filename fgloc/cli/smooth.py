"""``fgloc smooth FLIGHT/ [--mode batch|fixed-lag] [--lag S] [--measurement ...] [--config FILE]
[--out DIR]``: the factor-graph smoother on a flight folder.

Writes the spec's outputs (section 4; the same files as ``fgloc ukf``) into
``FLIGHT/out/smoother-<mode>/`` by default, with the figures, and prints a one-screen summary.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from fgloc.cli import add_json_flag, emit_json, finite_float, result_printer, status


def register(subparsers) -> None:
    p = subparsers.add_parser("smooth", help="run the factor-graph smoother on a flight folder",
                              description="Smooth a flight folder with the GTSAM factor graph (RAE landmark "
                              "factors, velocity-between factors, attitude priors, one O_LA) and write "
                              "trajectory.tum, trajectory.csv, summary.json and figures.")
    p.add_argument("flight", type=Path, metavar="FLIGHT", help="flight folder (flight-format spec)")
    p.add_argument("--mode", choices=("batch", "fixed-lag"), default="batch",
                   help="batch Levenberg-Marquardt over the whole flight, or the fixed-lag smoother")
    p.add_argument("--lag", type=finite_float("--lag"), default=None, metavar="S", help="fixed-lag window in seconds "
                   "(default: fixed_lag.lag of the config)")
    p.add_argument("--measurement", choices=("auto", "thesis", "propagated", "corners"), default=None,
                   help="landmark noise model (default: measurement.model of the config)")
    p.add_argument("--no-calibration", action="store_true",
                   help="do not calibrate the flight's constants (time offset, velocity latency, camera "
                   "misalignment, landmark positions, rolling shutter): the declared values are taken as true; "
                   "writes FLIGHT/out/smoother-<mode>-nocal/ (the calibrated run's folder is left alone)")
    p.add_argument("--estimate-readout", action="store_true",
                   help="refine the rolling shutter's readout_time of camera.yaml as well")
    p.add_argument("--calibration", type=Path, default=None, metavar="SUMMARY",
                   help="start from the calibration of an earlier run (its summary.json), e.g. a batch run "
                   "before --mode fixed-lag; a campaign's summary.json (fgloc campaign) gives the site's map and "
                   "the drone's lens with their sigmas as this flight's priors")
    p.add_argument("--refine-landmarks", action="store_true",
                   help="treat landmark positions as variables even without a placement_sigma in landmarks.yaml")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="YAML file with a 'smoother:' section (default: bundled configs/smoother.yaml)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default FLIGHT/out/smoother-<mode>/, with --no-calibration "
                        "FLIGHT/out/smoother-<mode>-nocal/)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    add_json_flag(p)
    p.set_defaults(func=run)


#: Appended to the estimator's name (and so its output folder, ``FLIGHT/out/smoother-batch-nocal/``)
#: by ``--no-calibration``.
NO_CALIBRATION_SUFFIX = "-nocal"


def run(args) -> int:
    from fgloc.errors import FglocError
    from fgloc.evaluation.table import format_table
    from fgloc.graph import load_smoother_config, smooth
    from fgloc.runs import run_on_flight

    cfg = load_smoother_config(args.config)
    if args.measurement:
        cfg = dataclasses.replace(cfg, measurement=dataclasses.replace(cfg.measurement, model=args.measurement))
    if args.no_calibration:
        cfg = cfg.without_calibration()
    if args.estimate_readout:
        cal = cfg.calibration
        cfg = dataclasses.replace(cfg, calibration=dataclasses.replace(
            cal, rolling_shutter=dataclasses.replace(cal.rolling_shutter, estimate_readout=True)))
    if args.refine_landmarks:
        cfg = dataclasses.replace(cfg, refinement=dataclasses.replace(cfg.refinement, enabled=True))
    if args.lag is not None and args.mode != "fixed-lag":
        raise FglocError(f"--lag: only with --mode fixed-lag (the {args.mode} smoother has no window)")
    start = priors = None
    if args.calibration is not None:
        from fgloc.flight import read_summary
        earlier = read_summary(args.calibration)
        start = earlier.get("calibration")
        if not isinstance(start, dict):
            raise FglocError(f"{args.calibration}: no 'calibration' mapping (write it with fgloc smooth)")
        start = dict(start, **{k: earlier[k] for k in ("landmark_alignment_angle", "landmark_alignment_sigma")
                               if k in earlier})
        if earlier.get("estimator") == "smoother-campaign":
            # a campaign's map and lens: this flight's priors (its own offset and mount are its own)
            if args.mode != "batch":
                raise FglocError(f"{args.calibration}: a campaign's calibration is a prior of the batch smoother "
                                 "(run --mode batch with it first, then --mode fixed-lag --calibration of that run)")
            priors, start = start, None
        else:
            from fgloc.graph.calibration import check_start
            check_start(start, args.calibration)

    if args.lag is not None and not args.lag > 0:
        raise FglocError(f"--lag: expected a positive number of seconds, got {args.lag}")
    say = result_printer(args)                       # results: stdout, or stderr under --json
    def estimate(flight):
        traj = smooth(flight, cfg, mode=args.mode, lag=args.lag, progress=not args.no_progress, calibration=start,
                      priors=priors)
        # keyed by what produced it: the uncalibrated smoother's outputs never replace the calibrated ones
        return dataclasses.replace(traj, estimator=traj.estimator + NO_CALIBRATION_SUFFIX) if args.no_calibration else traj

    done = run_on_flight(args.flight, estimate,
                         out_dir=args.out, progress=not args.no_progress, plots=not args.no_plots,
                         on_detect=lambda report: status(f"smooth: {report.one_line()}"))
    traj, acc, out = done.trajectory, done.accuracy, done.out_dir
    i = traj.info
    name = traj.estimator
    say(f"{name}: {len(traj)} frames ({i['frames_with_landmarks']} with landmarks), "
          f"{i['detections']} detections of {len(i['landmarks_seen'])} landmarks, "
          f"measurement model '{i['measurement_model']}'")
    say(f"{name}: O_LA = {traj.o_la:.5f} +- {traj.o_la_sigma:.5f} rad"
          + {"pairs": "", "vision-yaw": " (started from the vision yaw: one landmark per frame)",
             "none": " (one landmark at a time and no corner pixels: O_LA is barely observable)"}[i["init_o_la_source"]])
    say(f"{name}: {i['robust_kernel']} kernel: {i['down_weighted']} detections down-weighted, "
          f"{i['rejected']} rejected by the chi-square gate ({i['gate_chi2']:.1f})")
    if i.unknown_id_detections:
        status(f"{name}: skipped {i.unknown_id_detections} detections of ids {i.unknown_ids} "
              "absent from landmarks.yaml")
    if i["frames_outside_telemetry"]:
        status(f"{name}: left out {i['frames_outside_telemetry']} frames outside the telemetry span")
    if i["telemetry_gaps_bridged"]:
        say(f"{name}: {i['telemetry_gaps_bridged']} frame intervals bridge telemetry gaps (inflated sigma)")
    for line in calibration_lines(i.get("calibration", {})):
        say(f"{name}: {line}")
    for w in i.get("warnings", []):
        status(f"{name}: warning: {w}")
    if acc is not None:
        say(format_table({name: acc}))
    if "update_ms_p95" in i:
        say(f"{name}: lag {i['lag_s']:g} s, update p50 {i['update_ms_p50']:.2f} ms, p95 {i['update_ms_p95']:.2f} ms")
    status(f"{name}: {i['total_s']:.2f} s; wrote {out}/")
    if args.json:
        from fgloc.flight import read_summary
        emit_json(read_summary(out / "summary.json"))
    return 0


def calibration_lines(cal: dict) -> list[str]:
    """One line per calibrated constant (spec section 5), with its 1-sigma."""
    out = []
    if "time_offset_sigma" in cal:
        out.append(f"time offset = {1e3 * cal['time_offset']:.2f} +- {1e3 * cal['time_offset_sigma']:.2f} ms")
    if "velocity_latency" in cal:
        out.append(f"velocity latency = {1e3 * cal['velocity_latency']:.1f} +- "
                   f"{1e3 * cal['velocity_latency_sigma']:.1f} ms")
    if "camera_misalignment" in cal:
        m, s = np.rad2deg(cal["camera_misalignment"]), np.rad2deg(cal["camera_misalignment_sigma"])
        out.append("camera misalignment = [" + ", ".join(f"{a:+.3f}" for a in m) + "] +- ["
                   + ", ".join(f"{b:.3f}" for b in s) + "] deg")
    if "readout_time" in cal:
        out.append(f"readout time = {1e3 * cal['readout_time']:.2f} +- {1e3 * cal['readout_time_sigma']:.2f} ms")
    if cal.get("landmark_offsets"):
        worst = max(cal["landmark_offsets"].items(), key=lambda kv: sum(v * v for v in kv[1]))
        rms = float(np.sqrt(np.mean([sum(v * v for v in off) for off in cal["landmark_offsets"].values()])))
        out.append(f"landmark offsets: rms {1e3 * rms:.1f} mm, largest id {worst[0]} "
                   f"[{worst[1][0]:+.4f}, {worst[1][1]:+.4f}, {worst[1][2]:+.4f}] m")
    return out
