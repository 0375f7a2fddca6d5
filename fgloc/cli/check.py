"""``fgloc check FLIGHT/ [--json]``: validate a flight folder and print what it holds."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fgloc.cli import add_json_flag, emit_json, result_printer
from fgloc.flightdata import repeated_id_rows
from fgloc.plausibility import flight_warnings


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check", help="validate a flight folder (spec flight-format.md) and print what it holds",
        description="Read every file of a flight folder with the strict readers, cross-checks and "
                    "physical plausibility checks the estimators rely on; print a summary, or one error "
                    "line naming the file, line or key (exit 1).")
    p.add_argument("flight", type=Path, metavar="FLIGHT", help="flight folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar while the images are decoded")
    add_json_flag(p)
    p.set_defaults(func=run)


def describe_flight(flight) -> list[str]:
    """Human-readable lines saying what a flight folder holds (for ``fgloc check``)."""
    out = [f"flight {flight.meta.name or flight.root.name}: {flight.root}"]
    c = flight.camera
    out.append(f"  camera       {c.image_size[0]}x{c.image_size[1]} px, fx {c.K[0, 0]:.1f} fy {c.K[1, 1]:.1f}, "
               f"{len(c.dist)} {c.distortion_model} distortion coefficients"
               + ("" if c.pixel_sigma is None else f", pixel sigma {c.pixel_sigma:g} px")
               + (f", rolling shutter {c.readout_time * 1000:g} ms" if c.readout_time else ""))
    lm = flight.landmarks
    ids = sorted(lm.by_id())
    out.append(f"  landmarks    {len(ids)} (ids {ids[0]}..{ids[-1]}), {lm.squares[0]}x{lm.squares[1]} squares of "
               f"{lm.square_size * 1000:g} mm, {len(lm.corners_own())} inner corners")
    tel = flight.telemetry
    span = tel.t[-1] - tel.t[0]
    extra = [n for n, v in (("heading", tel.heading), ("lat/lon/alt", tel.lla), ("body rates", tel.rates_frd))
             if v is not None]
    out.append(f"  telemetry    {len(tel.t)} rows over {span:.2f} s ({(len(tel.t) - 1) / span:.2f} Hz) from "
               f"{Path(tel.source).name}" + (f", with {', '.join(extra)}" if extra else ""))
    if flight.frames is not None:
        fr = flight.frames
        if len(fr.t):
            out.append(f"  frames       {len(fr.t)} over [{fr.t[0]:.2f}, {fr.t[-1]:.2f}] s")
            outside = int(np.sum((fr.t + flight.meta.time_offset < tel.t[0]) |
                                 (fr.t + flight.meta.time_offset > tel.t[-1])))
            if outside:
                out.append(f"  warning      {outside} frames lie outside the telemetry span")
        else:
            out.append("  frames       0")
    if flight.detections is not None:
        d = flight.detections
        known = np.isin(d.landmark_id, ids)
        out.append(f"  detections   {len(d.frame)} rows in {len(np.unique(d.frame))} frames, "
                   f"{len(np.unique(d.landmark_id))} distinct landmarks"
                   + (", with corner pixels" if d.corners_px is not None else ", no corner pixels"))
        if not np.all(known):
            out.append(f"  warning      {int(np.sum(~known))} detections name ids not in landmarks.yaml: "
                       f"{sorted(set(d.landmark_id[~known].tolist()))[:10]}")
        repeated = len(repeated_id_rows(d))
        if repeated:
            out.append(f"  note         {repeated} detections repeat an id within their frame (allowed, spec v2: "
                       "possibly misread ids, counted by the estimators as repeated_id_detections)")
    if flight.groundtruth is not None:
        g = flight.groundtruth
        out.append(f"  groundtruth  {len(g.t)} rows" + (", with orientation" if g.q_L_B is not None else ""))
    if flight.meta.time_offset:
        out.append(f"  time offset  {flight.meta.time_offset:g} s")
    if flight.frames is None and flight.detections is None:
        out.append("  warning      neither frames.csv nor detections.csv: nothing to localise from")
    for w in flight_warnings(flight):
        out.append(f"  warning      {w}")
    out.extend(_antenna_lines(flight))
    return out


def _antenna_lines(flight) -> list[str]:
    """antenna.yaml and samples.csv (spec section 6), read strictly when present."""
    from fgloc.antenna.files import ANTENNA_FILE, SAMPLES_FILE, read_antenna, read_samples
    out = []
    root = Path(flight.root)
    if (root / ANTENNA_FILE).exists():
        a = read_antenna(root / ANTENNA_FILE)
        out.append(f"  antenna      AUT at ({', '.join(f'{v:.3f}' for v in a.aut_origin)}) m, yaw {a.aut_yaw:g} rad; "
                   f"source lever arm |{np.linalg.norm(a.lever_arm):.3f}| m, dipole ({', '.join(f'{v:.3f}' for v in a.axis)})")
    if (root / SAMPLES_FILE).exists():
        s = read_samples(root / SAMPLES_FILE, flight.meta.time_origin_unix)
        out.append(f"  samples      {len(s)} over [{s.t[0]:.3f}, {s.t[-1]:.3f}] s (camera clock)"
                   + (f", passing through {', '.join(s.columns)}" if s.columns else ""))
    return out


def flight_summary(flight) -> dict:
    """What ``fgloc check --json`` prints: the counts :func:`describe_flight` says."""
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
        "warnings": flight_warnings(flight),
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
    from fgloc.flight import check_estimable, read_flight

    from fgloc.vision.pipeline import check_images

    flight = read_flight(args.flight)
    check_estimable(flight)
    decoded = check_images(flight, progress=not args.no_progress)
    say = result_printer(args)
    for line in describe_flight(flight):
        say(line)
    if decoded:
        say(f"  images       {decoded} decoded, each {flight.camera.image_size[0]}x{flight.camera.image_size[1]} "
            "px as camera.yaml says")
    say("ok: the flight folder follows flight-format.md")
    if args.json:
        emit_json(flight_summary(flight))
    return 0
