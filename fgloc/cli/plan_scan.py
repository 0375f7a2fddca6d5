"""``fgloc plan scan FLIGHT_OR_ANTENNA [--cuts E,H | --raster SPACING] [--length M] [--height M]
[--speed M/S] [--hover S] --out mission.waypoints``: a mission that samples the antenna's
pattern (QGC WPL 110, WGS-84 from landmarks.yaml ``origin_lla`` and ``o_la``), checked for
landmark coverage along the flown path, and its picture."""
from __future__ import annotations

import math
from pathlib import Path

from fgloc.cli import status


def register(subparsers) -> None:
    p = subparsers.add_parser("plan-scan", help="a mission that samples the antenna pattern (also: fgloc plan scan)",
                              description="From antenna.yaml, the E- and H-plane cuts or a raster as a QGC WPL 110 "
                              "mission in WGS-84 (from landmarks.yaml origin_lla and o_la), checked for landmark "
                              "coverage (>= 3 sheets fully in view) along the path, with a PNG of path, landmarks "
                              "and AUT.")
    p.add_argument("antenna", type=Path, metavar="ANTENNA", help="antenna.yaml, or a flight folder holding it")
    p.add_argument("--landmarks", type=Path, default=None, help="landmarks.yaml (default: beside antenna.yaml)")
    p.add_argument("--camera", type=Path, default=None, help="camera.yaml (default: beside landmarks.yaml, else "
                                                               "the thesis camera)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--cuts", default=None, metavar="E,H", help="the cuts to fly, in order (default E,H)")
    g.add_argument("--raster", type=float, default=None, metavar="SPACING", help="a raster, lanes SPACING m apart")
    p.add_argument("--length", type=float, default=4.0, help="m, each cut's length / the raster's side (default 4)")
    p.add_argument("--height", type=float, default=2.5, help="m above the AUT's reference point (default 2.5)")
    p.add_argument("--speed", type=float, default=0.5, help="m/s (default 0.5)")
    p.add_argument("--hover", type=float, default=3.0, help="s of hover at the ends (default 3)")
    p.add_argument("--out", type=Path, default=Path("scan.waypoints"), help="the mission file (default scan.waypoints)")
    p.add_argument("--config", default=None, help="YAML with a 'plan:' section (default: the bundled plan.yaml)")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.antenna.files import read_antenna
    from fgloc.antenna.mission import site_origin, write_mission
    from fgloc.antenna.scan import check_scan, cut_mission, plot_scan, raster_mission
    from fgloc.errors import FglocError
    from fgloc.flight import read_landmarks
    from fgloc.plan import load_plan_config, plan_camera

    a_path = args.antenna / "antenna.yaml" if args.antenna.is_dir() else args.antenna
    l_path = args.landmarks if args.landmarks is not None else a_path.with_name("landmarks.yaml")
    for name, v, lo, hi in (("--length", args.length, 0.0, 1000.0), ("--height", args.height, 0.0, 1000.0),
                            ("--speed", args.speed, 0.0, 50.0), ("--hover", args.hover, -1e-12, 3600.0)):
        if not (math.isfinite(v) and lo < v <= hi):
            raise FglocError(f"{name}: expected a value in ({lo:g}, {hi:g}], got {v}")
    antenna = read_antenna(a_path)
    if not l_path.is_file():
        raise FglocError(f"{l_path}: not found (the site's landmarks.yaml; --landmarks FILE)")
    landmarks = read_landmarks(l_path)
    origin, o_la = site_origin(landmarks, str(l_path))
    if args.raster is not None:
        mission = raster_mission(antenna, args.raster, args.length, args.height, args.speed, args.hover)
    else:
        cuts = tuple(c.strip().upper() for c in (args.cuts or "E,H").split(",") if c.strip())
        mission = cut_mission(antenna, cuts, args.length, args.height, args.speed, args.hover)
    camera, source = plan_camera(l_path, args.camera)
    check = check_scan(mission, landmarks, camera, load_plan_config(args.config))
    write_mission(args.out, mission, origin, o_la)
    png = plot_scan(check, landmarks, antenna, args.out.with_suffix(".png"))
    print(f"scan: {len(mission.points_L)} waypoints -> {args.out} (QGC WPL 110, WGS-84); camera: {source}")
    for line in check.lines():
        print(line)
    status(f"scan: wrote {png}")
    return 0
