"""``fgloc check FLIGHT/``: validate a flight folder and print what it holds."""
from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check", help="validate a flight folder (spec flight-format.md) and print what it holds",
        description="Read every file of a flight folder with the strict readers, cross-checks and "
                    "physical plausibility checks the estimators rely on; print a summary, or one error "
                    "line naming the file, line or key (exit 1).")
    p.add_argument("flight", type=Path, metavar="FLIGHT", help="flight folder")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.flight import check_estimable, describe_flight, read_flight

    flight = read_flight(args.flight)
    check_estimable(flight)
    print("\n".join(describe_flight(flight)))
    print("ok: the flight folder follows flight-format.md")
    return 0
