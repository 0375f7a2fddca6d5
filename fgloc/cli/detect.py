"""``fgloc detect FLIGHT/ [--workers N]``: the flight's images/ -> detections.csv.

Runs the landmark detector over every frame listed in frames.csv (a process pool, a
progress bar), reusing the cached result of every image unchanged since the last run, and
writes detections.csv with the 24 corner columns; prints what was found, skipped and rejected.
"""
from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("detect", help="detect the landmarks in a flight's images/ -> detections.csv",
                              description=__doc__.splitlines()[0].split(": ", 1)[1])
    p.add_argument("flight", type=Path, metavar="FLIGHT", help="flight folder with images/ and frames.csv")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="detection processes (default from configs/detector.yaml: one per core; 1 = no pool)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="YAML file with 'detector:' / 'pipeline:' sections (default: bundled detector.yaml)")
    p.add_argument("--out", type=Path, default=None, metavar="CSV",
                   help="where to write (default FLIGHT/detections.csv)")
    p.add_argument("--force", action="store_true", help="ignore the cache: detect every frame again")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    import logging

    from fgloc.vision.pipeline import detect_flight, load_detector_config

    logging.basicConfig(format="fgloc: warning: %(message)s", level=logging.WARNING)
    detector_cfg, pipeline_cfg = load_detector_config(args.config)
    report = detect_flight(args.flight, config=detector_cfg, pipeline=pipeline_cfg, workers=args.workers,
                           progress=not args.no_progress, force=args.force, out=args.out)
    for line in report.summary_lines():
        print(f"detect: {line}")
    return 0
