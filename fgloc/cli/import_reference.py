"""``fgloc import-reference SRC --flight FLIGHT [--survey FILE | --origin LAT,LON,H --o-la RAD]
[--lever-arm X,Y,Z] [--gps N] [--keep-unfixed] [--out FILE]``: a reference trajectory ->
FLIGHT/groundtruth.csv, the body origin in L on the camera clock.

SRC: an RTK track (RTKLIB .pos, or a DataFlash log's GPS / GPS2; needs --survey or --origin
and --o-la) or poses already in L (TUM ``t x y z qx qy qz qw``, EuRoC CSV, or the
groundtruth.csv layout ``t,x,y,z[,qx,qy,qz,qw]``; Unix times are put on the camera clock with
flight.yaml time_origin_unix).  Rows without an RTK fixed solution are dropped and counted
per fix type (--keep-unfixed keeps them, marked in column ``fixed``).  A reference more than
1 km from L's origin, or whose times do not overlap the flight's frames, is refused."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from fgloc.cli import finite_float


def _triple(text, what):
    from fgloc.errors import FglocError
    try:
        v = [float(x) for x in str(text).split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise FglocError(f"{what}: expected three comma-separated numbers, got {text!r}")
    return v


def register(subparsers) -> None:
    p = subparsers.add_parser("import-reference", help="an RTK track -> groundtruth.csv in L",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("src", type=Path, help="RTKLIB .pos file, DataFlash .bin log, or poses in L (TUM / CSV)")
    p.add_argument("--flight", type=Path, required=True, help="the flight folder (flight.yaml time_origin_unix)")
    p.add_argument("--survey", type=Path, default=None, help="landmark survey in lat/lon (fgloc landmarks layout --survey)")
    p.add_argument("--origin", default=None, help="L's origin: lat,lon (degrees),height (m)")
    p.add_argument("--o-la", type=finite_float("--o-la"), default=None, help="landmark alignment angle O_LA, rad")
    p.add_argument("--lever-arm", default=None, help="antenna in the body frame B (FLU), x,y,z metres")
    p.add_argument("--gps", type=int, default=None, help="DataFlash: GPS instance 1 or 2 (default: most RTK fixes)")
    keep = p.add_mutually_exclusive_group()
    keep.add_argument("--fixed-only", action="store_true",
                      help="drop rows without an RTK fixed solution (the default)")
    keep.add_argument("--keep-unfixed", action="store_true",
                      help="keep rows without an RTK fixed solution, marked fixed = 0 in groundtruth.csv")
    p.add_argument("--out", type=Path, default=None, help="file to write (default FLIGHT/groundtruth.csv)")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.reference import import_reference

    origin = None
    if args.origin is not None:
        lat, lon, h = _triple(args.origin, "--origin")
        origin = [math.radians(lat), math.radians(lon), h]
    lever = _triple(args.lever_arm, "--lever-arm") if args.lever_arm else None
    path, ref = import_reference(args.src, args.flight, origin, args.o_la, args.survey, lever,
                                 None if args.gps is None else args.gps - 1, not args.keep_unfixed, args.out)
    fixed = f", {int(ref.fixed.sum())} RTK fixed" if ref.rtk else ""
    print(f"{args.src} -> {path}: {len(ref.t)} rows{fixed}, t {ref.t[0]:.3f}..{ref.t[-1]:.3f} s")
    for line in ref.notes:
        print(f"  {line}")
    return 0
