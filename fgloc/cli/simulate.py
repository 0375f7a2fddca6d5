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
    p.add_argument("--mission", type=Path, default=None, metavar="FILE",
                   help="fly this QGC WPL 110 mission (minimum-jerk legs, its hold times) over the site of "
                        "--landmarks, and write antenna.yaml, samples.csv (a 50 Hz receiver on UTC) and "
                        "source_truth.csv (the true source at each sample)")
    p.add_argument("--landmarks", type=Path, default=None, metavar="FILE",
                   help="with --mission: the site's landmarks.yaml (origin_lla and o_la, spec v3)")
    p.add_argument("--antenna", type=Path, default=None, metavar="FILE",
                   help="with --mission: antenna.yaml (default: an AUT at the layout's centre, a dipole 30 cm below)")
    p.add_argument("--heading", choices=("hold", "follow"), default="hold",
                   help="with --mission: the heading held along +Y_L or following the path")
    p.add_argument("--mission-speed", type=float, default=1.0, metavar="M/S",
                   help="with --mission: the speed before any DO_CHANGE_SPEED item (default 1)")
    p.add_argument("--campaign", type=int, default=None, metavar="N",
                   help="simulate N flights of one drone over one site into OUT/flight_00.. and OUT/campaign.yaml "
                        "(one true map, lens and mount; per flight its own attitude bias, clock offset and a "
                        "trajectory kind cycling snake, lawnmower, cross, hover; --seed seeds the campaign)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="seconds of flight to record (default: the trajectory's own length)")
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

    if args.duration is not None and not args.duration > 0:
        raise FglocError(f"--duration: expected a positive number of seconds, got {args.duration}")
    if args.campaign is not None:
        if args.images:
            raise FglocError("--images: not with --campaign (render each flight with fgloc simulate)")
        from fgloc.campaign.simulate import simulate_campaign
        results = simulate_campaign(args.out, args.campaign, seed=args.seed, config=args.config, world=args.world,
                                    duration=args.duration, progress=not args.no_progress)
        kinds = ", ".join(r.truth.path.kind for r in results)
        print(f"simulated a campaign of {len(results)} flights ({kinds}; world {args.world}) -> {args.out}")
        return 0
    config = load_sim_config(args.config)
    if args.duration is not None:
        config = config.replace(duration=float(args.duration))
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
    if args.mission is None and (args.landmarks or args.antenna):
        raise FglocError("--landmarks and --antenna go with --mission FILE")
    sim = None
    if args.mission is not None:
        from fgloc.antenna.files import read_antenna
        from fgloc.antenna.simulate import simulate_mission, write_mission_simulation

        if args.landmarks is None:
            raise FglocError("--mission needs --landmarks FILE: the site's landmarks.yaml with origin_lla and o_la")
        if not (args.mission_speed > 0 and args.mission_speed < 50):
            raise FglocError(f"--mission-speed: expected m/s in (0, 50), got {args.mission_speed}")
        sim = simulate_mission(args.mission, args.landmarks, config, seed=args.seed, world=world,
                               antenna=read_antenna(args.antenna) if args.antenna else None, heading=args.heading,
                               progress=not args.no_progress, mission_speed=args.mission_speed)
        result = sim.result
    else:
        result = simulate(config, seed=args.seed, world=world, progress=not args.no_progress)
    out = args.out
    # the whole folder (rendered images included) is written beside OUT and swapped in at the
    # end: a killed or failed run leaves no partial flight that check would pass
    with atomic_folder(out) as tmp:
        if sim is not None:
            write_mission_simulation(sim, tmp)
            print(f"mission: {len(sim.t_unix)} receiver samples at 50 Hz (UTC), antenna.yaml, source_truth.csv")
        else:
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
