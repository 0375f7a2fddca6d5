"""``fgloc landmarks print --ids 0-14 --out DIR [--layout landmarks.yaml] [--page A4|A3]``:
printable landmark sheets (A3 vector PDF at true scale + 300 dpi PNG, spec section 3) and a
layout sheet of a landmarks.yaml.

``fgloc landmarks layout (--thesis | --grid NxM --spacing S | --survey FILE) --out
landmarks.yaml``: write a landmarks.yaml — the thesis layout, a grid, or the surveyed sheets
(corner 0 and a second inner corner per sheet, CSV ``id,corner,x,y,z`` in metres or
``id,corner,lat,lon,alt`` in degrees; lat/lon also give the landmark alignment angle O_LA) —
and its layout sheet beside it."""
from __future__ import annotations

import argparse
import re
from pathlib import Path

from fgloc.cli import finite_float, status

#: --dpi range of the PNG sheets.
MIN_DPI, MAX_DPI = 10.0, 600.0


def register(subparsers) -> None:
    p = subparsers.add_parser("landmarks", help="landmark maps, printable landmark sheets and layout sheets",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="landmarks_command", metavar="ACTION")
    pr = sub.add_parser("print", help="write per-id A3 PDF + PNG (and a layout sheet)")
    pr.add_argument("--ids", default=None,
                    help="ids to print, e.g. 0-14 or 0,2,5-7 (default: the ids of --layout, else 0-14)")
    pr.add_argument("--out", required=True, help="output folder")
    pr.add_argument("--layout", default=None, help="landmarks.yaml: also write layout.png / layout.pdf")
    pr.add_argument("--dpi", type=finite_float("--dpi"), default=300.0, help="PNG resolution (default 300)")
    pr.add_argument("--page", choices=("A4", "A3"), default="A4", help="paper of the layout sheet (default A4)")
    pr.add_argument("--no-progress", action="store_true", help="no progress bar")
    pr.set_defaults(func=run)
    la = sub.add_parser("layout", help="write a landmarks.yaml: the thesis layout, a grid or a survey")
    src = la.add_mutually_exclusive_group(required=True)
    src.add_argument("--thesis", action="store_true", help="the thesis layout (15 landmarks, Figure 7.1)")
    src.add_argument("--grid", default=None, metavar="NxM", help="N columns along X_L by M rows along Y_L")
    src.add_argument("--survey", type=Path, default=None, help="surveyed corners, CSV (see above)")
    la.add_argument("--spacing", type=finite_float("--spacing"), default=None, help="--grid: metres between landmarks")
    la.add_argument("--square-size", type=finite_float("--square-size"), default=0.07, help="printed square size, m (default 0.07)")
    la.add_argument("--enu", action="store_true", help="--survey in metres: x, y, z are east, north, up (gives O_LA)")
    la.add_argument("--placement-sigma", type=finite_float("--placement-sigma"), default=None, help="how well the positions are known, m (1 sigma)")
    la.add_argument("--out", type=Path, required=True, help="landmarks.yaml to write")
    la.add_argument("--page", choices=("A4", "A3"), default="A4", help="paper of the layout sheet (default A4)")
    la.set_defaults(func=run_layout)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run(args) -> int:
    from fgloc.errors import FglocError
    from fgloc.flight import read_landmarks
    from fgloc.vision.artwork import ID_BITS, parse_ids, write_landmark_sheets
    from fgloc.vision.layout_sheet import write_layout_sheet

    layout = read_landmarks(args.layout) if args.layout else None
    if not MIN_DPI <= args.dpi <= MAX_DPI:           # an A3 page at 600 dpi is 70 Mpx already
        raise FglocError(f"--dpi: expected a resolution in [{MIN_DPI:g}, {MAX_DPI:g}], got {args.dpi}")
    if args.ids is not None:
        for number in re.findall(r"\d+", args.ids):   # before any range is expanded
            if len(number) > 6 or int(number) >= 2**ID_BITS:
                raise FglocError(f"--ids: id {number if len(number) <= 12 else number[:12] + '...'} is outside "
                                 f"0..{2**ID_BITS - 1} ({ID_BITS} id bits)")
        try:
            ids = parse_ids(args.ids)
        except ValueError as exc:
            raise FglocError(f"--ids: {exc}") from None
    elif layout is not None:
        ids = sorted({int(lm.id) for lm in layout.landmarks})
    else:
        ids = list(range(15))
    if layout is not None:
        bad = [i for i in sorted({int(lm.id) for lm in layout.landmarks}) if not 0 <= i < 16]
        if bad:
            raise FglocError(f"{args.layout}: landmark id {bad[0]} cannot be printed (4 id bits: 0..15)")
    paths = write_landmark_sheets(ids, args.out, dpi=args.dpi, progress=not args.no_progress)
    if layout is not None:
        paths += write_layout_sheet(layout, args.out, title=f"{args.layout}: {len(layout.landmarks)} landmarks",
                                    page=args.page)
    status(f"landmarks: wrote {len(ids)} landmark sheets (PDF A3 at 100% scale, {args.dpi:g} dpi PNG) -> {args.out}")
    if layout is not None:
        status(f"landmarks: layout sheet -> {paths[-2]}, {paths[-1]}")
    return 0


def run_layout(args) -> int:
    import math
    from dataclasses import replace

    import numpy as np

    from fgloc.errors import FglocError
    from fgloc.flight import write_landmarks
    from fgloc.survey import grid_map, survey_map, thesis_map
    from fgloc.vision.layout_sheet import write_layout_sheet

    if not (math.isfinite(args.square_size) and args.square_size > 0):
        raise FglocError(f"--square-size: expected metres > 0, got {args.square_size}")
    notes = []
    if args.thesis:
        lmap = thesis_map()
    elif args.grid is not None:
        try:
            n, m = (int(v) for v in args.grid.lower().split("x"))
            if n < 1 or m < 1:
                raise ValueError
        except ValueError:
            raise FglocError(f"--grid: expected NxM such as 3x5, got {args.grid!r}") from None
        if args.spacing is None or not (math.isfinite(args.spacing) and args.spacing > 0):
            raise FglocError("--grid needs --spacing S, metres > 0")
        try:
            lmap = grid_map(n, m, args.spacing)
        except ValueError as exc:
            raise FglocError(f"--grid: {exc}") from None
    else:
        res = survey_map(args.survey, args.square_size, enu=args.enu)
        lmap, notes = res.landmarks, list(res.notes)
        if res.origin_lla is not None:           # spec v3: the site's WGS-84 origin, degrees
            lat, lon, h = (float(v) for v in res.origin_lla)
            lmap = replace(lmap, origin_lla=np.array([math.degrees(lat), math.degrees(lon), h]))
        if res.o_la is not None:
            lmap = replace(lmap, o_la=float(res.o_la))
    lmap = replace(lmap, square_size=float(args.square_size))
    if args.placement_sigma is not None:
        lmap = replace(lmap, placement_sigma=float(args.placement_sigma))
    write_landmarks(lmap, args.out)
    sheet = write_layout_sheet(lmap, args.out.parent, stem=f"{args.out.stem}_layout", page=args.page,
                               title=f"{args.out.name}: {len(lmap.landmarks)} landmarks")
    print(f"wrote {args.out} ({len(lmap.landmarks)} landmarks), layout sheet {sheet[1]}")
    for line in notes:
        print(f"  {line}")
    return 0
