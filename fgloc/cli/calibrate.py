"""``fgloc calibrate 'IMAGES*.jpg' --pattern 9x6 --square 0.025 [--model plumb_bob|equidistant]
[--fit-k3] [--out camera.yaml]``: OpenCV chessboard calibration -> the spec's camera.yaml,
with the RMS and per-view reprojection errors printed (outlier views named) and kept as
comments in the file, and a coverage / residual figure beside it (camera.png)."""
from __future__ import annotations

import argparse
from pathlib import Path

from fgloc.cli import finite_float, status


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="calibrate the camera from chessboard photos",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("images", nargs="+", help="image files or quoted glob patterns")
    p.add_argument("--pattern", default="9x6", help="inner corners, COLUMNSxROWS (default 9x6)")
    p.add_argument("--square", type=finite_float("--square"), default=0.025, help="square size, metres (default 0.025)")
    p.add_argument("--model", choices=("plumb_bob", "equidistant"), default="plumb_bob",
                   help="lens model: plumb_bob (k1 k2 p1 p2 [k3]) or equidistant (fisheye k1..k4)")
    p.add_argument("--fit-k3", action="store_true", help="plumb_bob: also fit k3 (wide lenses; off by default)")
    p.add_argument("--out", default="camera.yaml", help="camera.yaml to write (default ./camera.yaml)")
    p.add_argument("--figure", default=None, help="coverage / residual figure (default: OUT with .png)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.vision.calibration import calibrate_images, parse_pattern, report_lines, write_calibration
    from fgloc.vision.calibration_plot import plot_calibration

    result = calibrate_images(args.images, parse_pattern(args.pattern), args.square, progress=not args.no_progress,
                              model=args.model, fit_k3=args.fit_k3)
    for line in report_lines(result):
        print(line)
    status(f"calibrate: wrote {write_calibration(result, args.out)}")
    figure = Path(args.figure) if args.figure else Path(args.out).with_suffix(".png")
    status(f"calibrate: figure {plot_calibration(result, figure)}")
    return 0
