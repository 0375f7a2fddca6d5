"""``fgloc import-images SRC --out FLIGHT [--times exif|trigger|video|pts FILE] [--log LOG] [--utc-offset +HH:MM]``:
a folder of images, or a video, -> FLIGHT/images and FLIGHT/frames.csv, with the capture
times on the camera clock (spec v2) and flight.yaml's time_origin_unix / time_offset when
the sources give them.

Times: ``exif`` (DateTimeOriginal + SubSecTimeOriginal + OffsetTimeOriginal), ``trigger``
(the camera trigger messages of --log, matched in order; dropped triggers and missed images
found from the gaps), ``pts FILE`` (a libcamera-vid / raspivid --save-pts file), ``video``
(a video's own per-frame timestamps; frames extracted losslessly as PNG)."""
from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("import-images", help="images or a video -> FLIGHT/images and frames.csv",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("src", type=Path, help="a folder of png/jpg images, or a video file (mp4, h264, ...)")
    p.add_argument("--out", type=Path, required=True, help="the flight folder to write into")
    p.add_argument("--times", nargs="+", metavar=("SOURCE", "FILE"), default=None,
                   help="exif | trigger | pts FILE | video (default: exif for images, video for a video)")
    p.add_argument("--log", type=Path, default=None, help="autopilot log (.bin / .tlog): camera triggers, Unix clock")
    p.add_argument("--utc-offset", default=None,
                   help="time zone of the camera clock for EXIF without OffsetTimeOriginal, e.g. +02:00")
    p.add_argument("--force", action="store_true", help="replace an existing frames.csv")
    p.add_argument("--no-progress", action="store_true", help="no progress bars (none either when stderr is no terminal)")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.capture import import_images, parse_utc_offset
    from fgloc.errors import FglocError

    times, pts = None, None
    if args.times:
        times = args.times[0]
        if times == "pts":
            if len(args.times) != 2:
                raise FglocError("--times pts: expected the timestamps file, --times pts FILE")
            pts = Path(args.times[1])
        elif len(args.times) != 1:
            raise FglocError(f"--times {times}: takes no file (only --times pts FILE does)")
    utc = None
    if args.utc_offset is not None:
        try:
            utc = parse_utc_offset(args.utc_offset)
        except ValueError as exc:
            raise FglocError(f"--utc-offset: {exc}") from None
    res = import_images(args.src, args.out, times=times, pts=pts, log=args.log, utc_offset=utc,
                        force=args.force, progress=not args.no_progress)
    t = res.frames.t
    span = f"{t[0]:.3f}..{t[-1]:.3f} s" if len(t) else "none"
    print(f"{len(t)} frames -> {args.out / 'images'}, {args.out / 'frames.csv'} (t {span})")
    for line in res.notes:
        print(f"  {line}")
    if res.meta.time_origin_unix is not None:
        print(f"  flight.yaml time_origin_unix {res.meta.time_origin_unix:.3f}")
    if res.meta.time_offset:
        print(f"  flight.yaml time_offset {res.meta.time_offset:.3f} s")
    return 0
