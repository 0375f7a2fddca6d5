"""``fgloc landmarks print --ids 0-14 --out DIR [--layout landmarks.yaml]``: printable
landmark sheets (A3 vector PDF at true scale + 300 dpi PNG, spec section 3) and a layout
sheet of a landmarks.yaml."""
from __future__ import annotations

import argparse
import re

#: --dpi range of the PNG sheets.
MIN_DPI, MAX_DPI = 10.0, 600.0


def register(subparsers) -> None:
    p = subparsers.add_parser("landmarks", help="printable landmark sheets and layout sheets",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="landmarks_command", metavar="ACTION")
    pr = sub.add_parser("print", help="write per-id A3 PDF + PNG (and a layout sheet)")
    pr.add_argument("--ids", default=None,
                    help="ids to print, e.g. 0-14 or 0,2,5-7 (default: the ids of --layout, else 0-14)")
    pr.add_argument("--out", required=True, help="output folder")
    pr.add_argument("--layout", default=None, help="landmarks.yaml: also write layout.png / layout.pdf")
    pr.add_argument("--dpi", type=float, default=300.0, help="PNG resolution (default 300)")
    pr.set_defaults(func=run)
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
    paths = write_landmark_sheets(ids, args.out, dpi=args.dpi, progress=True)
    if layout is not None:
        paths += write_layout_sheet(layout, args.out, title=f"{args.layout}: {len(layout.landmarks)} landmarks")
    print(f"wrote {len(ids)} landmark sheets (PDF A3 at 100% scale, {args.dpi:g} dpi PNG) -> {args.out}")
    if layout is not None:
        print(f"layout sheet -> {paths[-2]}, {paths[-1]}")
    return 0
