"""``fgloc plan landmarks.yaml --altitude 3 [--path FILE]``: where (and how often along a
planned path) at least three landmarks are fully in view, a coverage map, and a suggested
spacing for the altitude and camera (thesis section 7.1)."""
from __future__ import annotations

import math
from pathlib import Path

from fgloc.cli import status


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plan", help="landmark coverage map and spacing suggestion for an altitude and camera",
        description="Count the landmarks whose whole sheet is in view (the simulator's rule) from a level body "
                    "at --altitude over the layout, and along --path if given; write OUT/coverage.png and "
                    "OUT/plan.json; suggest the staggered pattern's spacing for this altitude and camera.")
    p.add_argument("landmarks", type=Path, help="landmarks.yaml (spec section 2)")
    p.add_argument("--altitude", type=float, required=True, help="height of the body above the landmarks, m")
    p.add_argument("--path", type=Path, default=None,
                   help="a planned path: TUM (t x y z qx qy qz qw) or a CSV with header t,x,y,z[,qx,qy,qz,qw] "
                        "(without attitude: level, heading along the direction of travel)")
    p.add_argument("--camera", type=Path, default=None,
                   help="camera.yaml (default: the one beside landmarks.yaml, else the thesis camera)")
    p.add_argument("--yaw", type=float, default=None, help="heading of body x from X_L for the map, degrees "
                                                          "(default: plan.yaml yaw_deg, along +Y_L)")
    p.add_argument("--config", default=None, help="YAML with a 'plan:' section (default: the bundled plan.yaml)")
    p.add_argument("--out", type=Path, default=Path("plan"), help="output folder (default: plan/)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    import json

    from fgloc.atomic import write_text
    from fgloc.errors import FglocError
    from fgloc.flight import read_landmarks
    from fgloc.plan import load_plan_config, plan_camera, plan_landmarks
    from fgloc.sweep.plots import plot_coverage

    from fgloc.plan import MAX_ALTITUDE

    if not (math.isfinite(args.altitude) and 0 < args.altitude <= MAX_ALTITUDE):
        raise FglocError(f"--altitude: expected metres in (0, {MAX_ALTITUDE:g}], got {args.altitude}")
    if args.yaw is not None and not (math.isfinite(args.yaw) and abs(args.yaw) <= 360):
        raise FglocError(f"--yaw: expected degrees in [-360, 360], got {args.yaw}")
    cfg = load_plan_config(args.config)
    landmarks = read_landmarks(args.landmarks)
    if not landmarks.landmarks:
        raise FglocError(f"{args.landmarks}: no landmarks listed")
    camera, camera_source = plan_camera(args.landmarks, args.camera)
    print(f"camera: {camera_source}")
    path = None
    if args.path is not None:
        from fgloc.evaluation.trajectory_files import read_poses
        poses = read_poses(args.path)
        path = (poses.t, poses.p, poses.R)
    report = plan_landmarks(landmarks, args.altitude, camera, cfg, path,
                            None if args.yaw is None else math.radians(args.yaw), progress=not args.no_progress)
    for line in report.lines:
        print(line)
    fig = plot_coverage(report.coverage, args.out / "coverage.png", cfg.min_visible)
    js = write_text(args.out / "plan.json", json.dumps(report.as_dict(), indent=2) + "\n")
    status(f"plan: wrote the coverage map {fig} and {js}")
    return 0
