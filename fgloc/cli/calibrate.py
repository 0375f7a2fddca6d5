"""``fgloc calibrate 'IMAGES*.jpg' --pattern 9x6 --square 0.025 [--out camera.yaml]``:
OpenCV chessboard calibration -> the spec's camera.yaml, with the RMS and per-view
reprojection errors printed and kept as comments in the file."""
from __future__ import annotations

import argparse

from fgloc.cli import status


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="calibrate the camera from chessboard photos",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("images", nargs="+", help="image files or quoted glob patterns")
    p.add_argument("--pattern", default="9x6", help="inner corners, COLUMNSxROWS (default 9x6)")
    p.add_argument("--square", type=float, default=0.025, help="square size, metres (default 0.025)")
    p.add_argument("--out", default="camera.yaml", help="camera.yaml to write (default ./camera.yaml)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.vision.calibration import calibrate_images, parse_pattern, report_lines, write_calibration

    result = calibrate_images(args.images, parse_pattern(args.pattern), args.square, progress=not args.no_progress)
    for line in report_lines(result):
        print(line)
    status(f"calibrate: wrote {write_calibration(result, args.out)}")
    return 0
