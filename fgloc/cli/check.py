"""``fgloc check FLIGHT/ [--json]``: validate a flight folder and print what it holds."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fgloc.cli import add_json_flag, emit_json, result_printer


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check", help="validate a flight folder (spec flight-format.md) and print what it holds",
        description="Read every file of a flight folder with the strict readers, cross-checks and "
                    "physical plausibility checks the estimators rely on; print a summary, or one error "
                    "line naming the file, line or key (exit 1).")
    p.add_argument("flight", type=Path, metavar="FLIGHT", help="flight folder")
    add_json_flag(p)
    p.set_defaults(func=run)


def flight_summary(flight) -> dict:
    """What ``fgloc check --json`` prints: the counts :func:`fgloc.flight.describe_flight` says."""
    c, lm, tel = flight.camera, flight.landmarks, flight.telemetry
    ids = sorted(lm.by_id())
    out: dict = {
        "flight": str(flight.root), "name": flight.meta.name, "ok": True,
        "camera": {"image_size": [int(v) for v in c.image_size], "fx": float(c.K[0, 0]), "fy": float(c.K[1, 1]),
                   "distortion_model": c.distortion_model, "pixel_sigma": c.pixel_sigma,
                   "readout_time": float(c.readout_time)},
        "landmarks": {"count": len(ids), "ids": ids},
        "telemetry": {"rows": int(len(tel.t)), "t_first": float(tel.t[0]), "t_last": float(tel.t[-1]),
                      "body_rates": tel.rates_frd is not None},
        "frames": None if flight.frames is None else int(len(flight.frames.t)),
        "detections": None, "groundtruth": None,
        "time_offset": float(flight.meta.time_offset),
    }
    if flight.detections is not None:
        d = flight.detections
        out["detections"] = {"rows": int(len(d.frame)), "frames": int(len(np.unique(d.frame))),
                             "landmarks": int(len(np.unique(d.landmark_id))),
                             "unknown_id_rows": int(np.sum(~np.isin(d.landmark_id, ids))),
                             "corner_pixels": d.corners_px is not None}
    if flight.groundtruth is not None:
        out["groundtruth"] = {"rows": int(len(flight.groundtruth.t)),
                              "orientation": flight.groundtruth.q_L_B is not None}
    return out


def run(args) -> int:
    from fgloc.flight import check_estimable, describe_flight, read_flight

    flight = read_flight(args.flight)
    check_estimable(flight)
    say = result_printer(args)
    for line in describe_flight(flight):
        say(line)
    say("ok: the flight folder follows flight-format.md")
    if args.json:
        emit_json(flight_summary(flight))
    return 0
