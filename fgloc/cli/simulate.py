"""``fgloc simulate OUT/``: simulate the thesis flight (or another configured one) into a
flight folder (spec section 2) plus truth.yaml, in the ideal world or one carrying a real
flight's error sources (``--world real`` or a world FILE); ``--images`` also renders the
camera frames (rolling shutter row by row, motion blur over the exposure)."""
from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate", help="simulate a flight into a flight folder (deterministic per seed)",
        description="Simulate a flight over printed landmarks: telemetry.csv, detections.csv (PnP on "
                    "noisy projected corners), frames.csv, groundtruth.csv, camera.yaml, landmarks.yaml, "
                    "and truth.yaml (true O_LA, time offset, true landmark positions and, under calibration:, every "
                    "true constant of the world: clock offset, velocity latency, camera misalignment, readout "
                    "time, pixel sigma, landmark offsets).")
    p.add_argument("out", type=Path, metavar="OUT",
                   help="output flight folder (created; an existing one must be empty unless --force)")
    p.add_argument("--force", action="store_true",
                   help="replace OUT even when it holds files (the whole folder is replaced, nothing of it kept)")
    p.add_argument("--config", default="thesis_sim.yaml",
                   help="YAML with a 'simulation:' section (default: the bundled thesis_sim.yaml)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--world", default="ideal", metavar="ideal|real|FILE",
                   help="error sources of the flight: ideal (none, the default), real (configs/world_real.yaml: "
                        "clock offset, velocity latency, placement, mount, attitude bias, rolling shutter, "
                        "exposure, lens, corner noise, gyro, RTK reference) or a YAML FILE with a 'world:' section")
    p.add_argument("--images", action="store_true",
                   help="also render images/ of every frame (fgloc.vision.render, slow at full resolution)")
    p.add_argument("--render-config", default=None,
                   help="YAML with a 'render:' section for --images (default: the bundled render.yaml)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.atomic import atomic_folder
    from fgloc.errors import FglocError
    from fgloc.sim import load_sim_config, load_world, simulate, write_simulation
    from fgloc.sim.simulate import check_world
    from fgloc.sim.world import world_path

    if not 0 <= args.seed < 2**63:
        raise FglocError(f"--seed: expected an integer in [0, 2**63), got {args.seed}")
    _check_out(args.out, args.force)

    config = load_sim_config(args.config)
    world = load_world(args.world)
    check_world(world, config, f"{world_path(args.world)}: world")
    render_config = None
    if args.images:
        from dataclasses import replace

        from fgloc.vision.render import load_render_config

        render_config = load_render_config(args.render_config)
        if render_config.resolution_scale != 1.0:
            # simulate with the rendered camera so detections.csv's corner pixels, camera.yaml
            # and images/ all share one camera
            config = config.replace(camera__resolution_scale=config.camera.resolution_scale
                                    * render_config.resolution_scale)
            render_config = replace(render_config, resolution_scale=1.0)
    result = simulate(config, seed=args.seed, world=world, progress=not args.no_progress)
    out = args.out
    # the whole folder (rendered images included) is written beside OUT and swapped in at the
    # end: a killed or failed run leaves no partial flight that check would pass
    with atomic_folder(out) as tmp:
        write_simulation(result, tmp)
        tr = result.truth
        n_seen = sum(len(v) > 0 for v in tr.visible)
        print(f"simulated {len(tr.t)} frames ({tr.t[-1] - tr.t[0]:.1f} s, {n_seen} with landmarks, "
              f"{len(result.flight.detections.frame)} detections, {len(result.flight.telemetry.t)} telemetry rows, "
              f"world {world.name}) -> {out}")
        if args.images:
            from fgloc.vision.render import render_flight

            report = render_flight(result, tmp, render_config, rng=args.seed, progress=not args.no_progress)
            print(f"rendered {report.n_frames} images -> {out / 'images'} ({report.seconds:.1f} s)")
    return 0


def _check_out(out: Path, force: bool) -> None:
    """OUT must be new or an empty folder, unless ``--force``."""
    from fgloc.errors import FglocError

    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise FglocError(f"{out}: exists and is not a folder; choose a new or empty folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise FglocError(f"{out}: folder is not empty; choose a new or empty folder, or --force to replace it whole")
