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


def run(args) -> int:
    from fgloc.flight import write_telemetry
    from fgloc.telemetry import read_log

    result = read_log(args.log, config=args.config)
    out = args.out if args.out is not None else args.log.with_name("telemetry.csv")
    write_telemetry(result.telemetry, out)
    print(result.format())
    status(f"import-telemetry: wrote {out} ({result.report.rows} rows)")
    if args.plot is not None:
        from fgloc.telemetry.plot import save_telemetry_figure
        save_telemetry_figure(result, args.plot)
        status(f"import-telemetry: wrote {args.plot}")
    return 0
