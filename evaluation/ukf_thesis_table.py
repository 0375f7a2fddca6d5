"""Monte Carlo of the thesis's simulation study (section 6.4, Table 6.2) with the reference UKF.

Simulates the thesis flight (configs/thesis_sim.yaml) for N seeds, runs the UKF in its
shipped configuration and in variants (eq. 4.13 taken literally: ``velocity: frame``; the
start prior inflated or not; the thesis_as_implemented preset), and prints per variant: the
Table 6.2 figures (mean over seeds +- their standard deviation), the share of frames with the truth inside +-3 sigma per axis
(worst seed too), the average NEES of the position (3 for a consistent filter), the O_LA
error and the run time per flight.

    python evaluation/ukf_thesis_table.py [--seeds 20] [--config FILE]

Timings are wall-clock on whatever else the machine is doing.
"""
from __future__ import annotations

import argparse
import dataclasses as dc
import time

import numpy as np

from fgloc.evaluation.table import COLUMNS, THESIS_TABLE_6_2, accuracy
from fgloc.sim import load_sim_config, simulate
from ukf_baseline import load_ukf_config, run_ukf


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--config", default=None)
    args = ap.parse_args()
    sim_cfg = load_sim_config(args.config)
    base = load_ukf_config(args.config)
    variants = {
        "shipped": base,
        "velocity: frame (eq. 4.13 literal)": dc.replace(base, velocity="frame"),
        "start prior inflation 1": dc.replace(base, initial_covariance=dc.replace(base.initial_covariance, inflation=1.0)),
        "start prior inflation 5": dc.replace(base, initial_covariance=dc.replace(base.initial_covariance, inflation=5.0)),
        "preset thesis_as_implemented": load_ukf_config("thesis_as_implemented"),
    }
    sims = [simulate(sim_cfg, seed=s) for s in range(args.seeds)]
    keys = [k for k, _, _ in COLUMNS]
    print(f"thesis flight, {args.seeds} seeds, {len(sims[0].flight.frames.t)} frames each")
    print(f"{'':38s}" + "".join(f"{lab:>16s}" for _, lab, _ in COLUMNS))
    print(f"{'thesis Table 6.2':38s}" + "".join(f"{THESIS_TABLE_6_2[k]:16.3f}" for k in keys))
    for name, cfg in variants.items():
        rows, inside, anees, dola, dt = [], [], [], [], []
        for res in sims:
            t0 = time.perf_counter()
            traj = run_ukf(res.flight, cfg, progress=False)
            dt.append(time.perf_counter() - t0)
            a = accuracy(traj, res.flight.groundtruth)
            rows.append([a[k] for k in keys])
            err = traj.p_L - res.truth.p_L
            inside.append((np.abs(err) <= 3 * traj.position_sigma).mean(axis=0))
            anees.append(np.mean(np.einsum("ni,nij,nj->n", err, np.linalg.inv(traj.position_cov), err)))
            dola.append(traj.o_la - res.truth.o_la)
        rows = np.array(rows, float)
        inside = np.array(inside)
        m, s = rows.mean(axis=0), rows.std(axis=0)
        print(f"{name:38s}" + "".join(f"{mi:9.3f}+-{si:5.3f}" for mi, si in zip(m, s)))
        print(f"{'':38s}inside 3 sigma X/Y/Z mean {inside.mean(0).round(4)}, worst seed {inside.min(0).round(4)}; "
              f"ANEES {np.mean(anees):.2f} (3 = consistent); O_LA error {1e3 * np.mean(np.abs(dola)):.3f} mrad mean |.|; "
              f"{1e3 * np.mean(dt):.0f} ms per flight")
    print("units: cm (X, Y, Z), degrees (yaw, pitch, roll); mean |error| over frames with landmarks in view")


if __name__ == "__main__":
    main()
