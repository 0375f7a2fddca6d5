"""The thesis UKF with misread landmark ids: no gate (the thesis) against ``--gate``.

Simulates the thesis flight (configs/thesis_sim.yaml) for N seeds, reassigns 10 / 30 / 50 %
of the detections' landmark ids to other ids of the map (seeded,
:func:`fgloc.evaluation.outliers.reassign_landmark_ids`) and runs the UKF without and with
its chi-square innovation gate (``innovation_gate``, default 16.27 = chi2(3) at 99.9 %).
Prints per rate: mean |error| X / Y / Z (cm, frames with landmarks; mean over seeds, worst
seed), the ratio to the clean flight, updates gated, seeds that warned about inconsistent
innovations and seeds that diverged.

    python evaluation/bench_outliers_ukf.py [--seeds 10] [--gate 16.27]
"""
from __future__ import annotations

import argparse
import dataclasses as dc

import numpy as np
from tqdm import tqdm

from fgloc.errors import FglocError
from fgloc.evaluation.outliers import reassign_landmark_ids
from fgloc.evaluation.table import accuracy
from fgloc.sim import load_sim_config, simulate
from ukf_baseline import load_ukf_config, run_ukf


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--gate", type=float, default=16.27)
    args = ap.parse_args()
    base = load_ukf_config()
    variants = {"no gate (thesis)": base, f"--gate {args.gate:g}": dc.replace(base, innovation_gate=args.gate)}
    sims = [simulate(load_sim_config(), seed=s) for s in range(args.seeds)]
    clean: dict[str, np.ndarray] = {}
    print(f"thesis flight, {args.seeds} seeds; mean |error| X / Y / Z in cm over frames with landmarks")
    print(f"{'wrong ids':>9s}  {'estimator':18s} {'mean over seeds':>26s} {'worst seed':>26s} "
          f"{'x clean (mean)':>20s}  gated/updates  warned  diverged")
    bar = tqdm(total=4 * len(variants) * args.seeds, desc="runs", leave=False)
    for share in (0.0, 0.1, 0.3, 0.5):
        for name, cfg in variants.items():
            errs, gated, updates, warned, failed = [], 0, 0, 0, 0
            for seed, sim in enumerate(sims):
                det, _ = reassign_landmark_ids(sim.flight.detections, sim.flight.landmarks.by_id(), share,
                                               rng=10_000 + seed)
                flight = dc.replace(sim.flight, detections=det)
                try:
                    traj = run_ukf(flight, cfg, progress=False)
                except FglocError:
                    failed += 1
                    bar.update(1)
                    continue
                a = accuracy(traj, flight.groundtruth)
                errs.append([a["x_cm"], a["y_cm"], a["z_cm"]])
                gated += traj.info["updates_gated"]
                updates += traj.info["updates"] + traj.info["updates_gated"]
                warned += bool(traj.info["warnings"])
                bar.update(1)
            e = np.array(errs, float).reshape(-1, 3)
            m, worst = e.mean(axis=0), e.max(axis=0)
            if share == 0.0:
                clean[name] = m
            ratio = m / clean[name]
            fmt = lambda v: " / ".join(f"{x:7.2f}" for x in v)   # noqa: E731
            tqdm.write(f"{100 * share:8.0f}%  {name:18s} {fmt(m):>26s} {fmt(worst):>26s} "
                       f"{' / '.join(f'{r:4.2f}' for r in ratio):>20s}  {gated:6d}/{updates:<6d}  "
                       f"{warned:3d}/{args.seeds:<3d} {failed:3d}")
    bar.close()


if __name__ == "__main__":
    main()
