"""``fgloc import-telemetry LOG [--out telemetry.csv] [--plot PNG] [--config FILE]``.

Reads a MAVLink ``.tlog`` or DataFlash ``.bin`` autopilot log, writes the spec's
telemetry.csv and prints what it used (messages, counts, time span, rate, gaps, what was
dropped and why).
"""
from __future__ import annotations

from pathlib import Path

from fgloc.cli import status


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "import-telemetry",
        help="read an autopilot log (.tlog / DataFlash .bin) into telemetry.csv",
        description="Read a MAVLink telemetry log (.tlog) or an ArduPilot DataFlash log (.bin) with "
                    "pymavlink, write the flight-format telemetry.csv and print what was used.")
    p.add_argument("log", type=Path, metavar="LOG", help="the autopilot log (.tlog or DataFlash .bin)")
    p.add_argument("--out", type=Path, default=None, metavar="CSV",
                   help="telemetry.csv to write (default: telemetry.csv beside the log)")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG",
                   help="also draw attitude, velocity and heading against time (gaps shaded)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="YAML with a 'telemetry:' section (default: the bundled configs/telemetry.yaml)")
    p.set_defaults(func=run)


#: Files that make a folder a flight folder (spec section 2) whose flight.yaml may be written.
FLIGHT_FILES = ("flight.yaml", "camera.yaml", "landmarks.yaml", "frames.csv")


def store_time_origin(folder: Path, unix_offset: float | None) -> str | None:
    """Keep the log's clock in the flight: flight.yaml ``time_origin_unix`` (spec v2: the UTC
    time of camera time 0) = ``unix_offset + time_offset`` when the folder is a flight folder
    and flight.yaml has none; a flight.yaml that has one keeps it.  Returns what was done, for
    the user, or None when the log has no UTC clock."""
    from dataclasses import replace

    from fgloc.flight import FlightMeta, read_flight_meta, write_flight_meta

    if unix_offset is None:
        return None
    if not any((folder / name).is_file() for name in FLIGHT_FILES):
        return (f"time_origin_unix not stored: {folder} is no flight folder (write telemetry.csv into one to "
                "keep the log's UTC clock in its flight.yaml)")
    path = folder / "flight.yaml"
    meta = read_flight_meta(path) if path.exists() else FlightMeta()
    origin = float(unix_offset) + float(meta.time_offset or 0.0)   # camera t = 0 is telemetry t = time_offset
    if meta.time_origin_unix is not None:
        return (f"{path} keeps its time_origin_unix {meta.time_origin_unix:.3f} (the log's clock gives "
                f"{origin:.3f}: {origin - meta.time_origin_unix:+.3f} s)")
    write_flight_meta(replace(meta, time_origin_unix=origin), path)
    return f"stored time_origin_unix {origin:.3f} (UTC of camera t = 0, from the log's clock) in {path}"


def run(args) -> int:
    from fgloc.flight import write_telemetry
    from fgloc.telemetry import read_log

    result = read_log(args.log, config=args.config)
    out = args.out if args.out is not None else args.log.with_name("telemetry.csv")
    write_telemetry(result.telemetry, out)
    print(result.format())
    status(f"import-telemetry: wrote {out} ({result.report.rows} rows)")
    note = store_time_origin(out.parent, result.report.unix_offset)
    if note:
        print(f"  {note}")
    if args.plot is not None:
        from fgloc.telemetry.plot import save_telemetry_figure
        save_telemetry_figure(result, args.plot)
        status(f"import-telemetry: wrote {args.plot}")
    return 0
