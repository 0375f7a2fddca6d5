"""``fgloc simulate --campaign N DIR``: N flights of one drone over one site.

One real-flight world (``--world``, default ``real``): one true map (the sheets' placement
errors), one lens error and one camera mount for every flight; per flight its own seed, hence
its own autopilot attitude bias, noise and clock offset (drawn uniformly within
:data:`CLOCK_SPREAD` of the world's), and a trajectory kind cycling through
:data:`KINDS`.  Writes ``DIR/flight_00 ..`` and ``DIR/campaign.yaml`` (last).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from fgloc.atomic import write_text
from fgloc.campaign.config import CAMPAIGN_FILE, campaign_text

KINDS = ("snake", "lawnmower", "cross", "hover")
#: s either side of the world's clock offset, each flight's own (a camera clock set by hand).
CLOCK_SPREAD = 0.3


def flight_name(i: int) -> str:
    return f"flight_{i:02d}"


def simulate_campaign(out_dir, n: int, seed: int = 0, config=None, world="real", duration: float | None = None,
                      kinds=KINDS, moved: dict | None = None, progress: bool = False):
    """Simulate the campaign into ``out_dir``; returns the list of :class:`SimResult`.

    ``duration``: seconds per flight (None: each trajectory's own length); ``moved``: flight
    index -> {landmark id: (dx, dy) m}, sheets displaced in that flight only (a flight that
    disagrees with the rest)."""
    from fgloc.flightdata import LandmarkMap
    from fgloc.sim import load_sim_config, load_world, simulate, write_simulation
    from fgloc.sim.simulate import shared_truth

    if n < 1:
        from fgloc.errors import FglocError
        raise FglocError(f"--campaign: expected at least 1 flight, got {n}")
    base = load_sim_config(config or "thesis_sim.yaml")
    wd = load_world(world)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([seed, 7211])
    shared = None
    results = []
    for i in range(n):
        kind = kinds[i % len(kinds)]
        cfg = base.replace(trajectory__kind=kind, time_offset=float(base.time_offset + rng.uniform(-CLOCK_SPREAD,
                                                                                                       CLOCK_SPREAD)))
        if duration is not None:
            cfg = cfg.replace(duration=float(duration))
        sh = shared
        if shared is not None and moved and i in moved:
            lms = []
            for lm in shared.landmarks.landmarks:
                d = moved[i].get(int(lm.id))
                lms.append(lm if d is None else replace(lm, position=np.asarray(lm.position, float)
                                                         + np.array([d[0], d[1], 0.0])))
            sh = replace(shared, landmarks=replace(shared.landmarks, landmarks=tuple(lms)))
        res = simulate(cfg, seed=seed * 1000 + i, world=wd, progress=progress, shared=sh)
        if shared is None:
            shared = shared_truth(res)
        write_simulation(res, out / flight_name(i))
        results.append(res)
    write_text(out / CAMPAIGN_FILE, campaign_text([flight_name(i) for i in range(n)]))
    return results
