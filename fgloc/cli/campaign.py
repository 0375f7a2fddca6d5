"""``fgloc campaign DIR [--workers N] [--scheduler ADDRESS]``: many flights of one drone over
one site solved as one (campaign.yaml names them and what they share); resumable."""
from __future__ import annotations

from pathlib import Path

from fgloc.cli import add_json_flag, emit_json, result_printer, status


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "campaign", help="solve the flights of a campaign together (shared map and lens)",
        description="Solve every flight of DIR/campaign.yaml alone, then all of them as one: the landmark map of "
                    "each site and the lens of each drone shared, poses, O_LA, time offset and camera misalignment "
                    "per flight (Levenberg-Marquardt over the shared variables, each flight a job that eliminates "
                    "its own).  Writes each flight's trajectory into FLIGHT/out/campaign/, DIR/summary.json (the "
                    "shared constants with sigmas, every flight solo vs in the campaign, flights that disagree), "
                    "DIR/out/campaign/SITE/landmarks.yaml and DRONE/camera.yaml.  A restarted run reuses every "
                    "finished linearisation (DIR/out/campaign/points/).")
    p.add_argument("dir", type=Path, metavar="DIR", help="campaign folder holding campaign.yaml and the flight folders")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the flights' jobs on an existing Dask distributed cluster (e.g. tcp://10.0.0.5:8786)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="YAML file with a 'smoother:' section (default: bundled configs/smoother.yaml)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fgloc.campaign import load_campaign
    from fgloc.campaign.run import SUMMARY_FILE, run_campaign
    from fgloc.errors import FglocError
    from fgloc.graph import load_smoother_config

    if args.workers is not None and args.workers < 1:
        raise FglocError(f"--workers: expected an integer >= 1, got {args.workers}")
    campaign = load_campaign(args.dir)
    cfg = load_smoother_config(args.config)
    done = run_campaign(campaign, cfg, workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress)
    s = done.summary
    say = result_printer(args)
    say(f"campaign {s['campaign']}: {s['flights']} flights, {s['shared_dimension']} shared parameters, "
        f"{s['iterations']} iterations ({s['lm_stop']}), {s['linearisations_computed']} linearisations "
        f"({s['linearisations_reused']} reused) on {s['backend']}")
    say(f"{'flight':<16} {'solo RMSE mm':>13} {'campaign mm':>12} {'chi2/dof':>10}")
    for r in s["per_flight"]:
        solo, camp = r["solo_position_rmse"], r["campaign_position_rmse"]
        say(f"{r['flight']:<16} {'-' if solo is None else f'{1000 * solo:.2f}':>13} "
            f"{'-' if camp is None else f'{1000 * camp:.2f}':>12} "
            f"{r['shared_chi2']:>6.1f}/{r['shared_dof']:<3}" + ("  DISAGREES" if r["disagrees"] else ""))
    for w in s["warnings"]:
        status(f"campaign: warning: {w}")
    status(f"campaign: summary -> {campaign.root / SUMMARY_FILE}")
    if getattr(args, "json", False):
        emit_json(s)
    return 0
