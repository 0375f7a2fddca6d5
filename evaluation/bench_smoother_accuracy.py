"""Accuracy benchmark of the factor-graph smoother.

Simulated thesis flights (fgloc.sim, configs/thesis_sim.yaml with the corner noise set to
0.5 px), over many seeds; per-axis position RMSE (frames with landmarks in view, the thesis's
rule; and over all frames), orientation error, and the position NEES, for the UKF (thesis
noise) and the batch and fixed-lag smoothers in each measurement mode, all on the same
flights.  Prints the table and the target ratios.  "batch thesis" is the smoother as configured
(Cauchy kernel, chi-square gate) with the thesis noise; since that noise is over-confident the
gate rejects about half of the detections, so the same noise without kernel and gate is shown
too.

    python evaluation/bench_smoother_accuracy.py [--seeds 20] [--pixel-sigma 0.5]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fgloc.graph import load_smoother_config, smooth          # noqa: E402
from fgloc.stats import chi2_ppf                              # noqa: E402
from fgloc.sim import load_sim_config, simulate               # noqa: E402

MODES = ("thesis", "propagated", "corners")


def rot_angle_deg(Ra, Rb):
    c = (np.einsum("nij,nij->n", Ra, Rb) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def timed(fn, *a, **k):
    t0 = time.perf_counter()
    tr = fn(*a, **k)
    return tr, time.perf_counter() - t0


def evaluate(pair, truth):
    tr, seconds = pair
    err = tr.p_L - truth.p_L
    vis = (tr.landmarks_in_view > 0) & np.all(np.isfinite(err), axis=1)
    ok = np.all(np.isfinite(err), axis=1)
    nees = np.full(len(err), np.nan)
    cov = tr.position_cov
    good = ok & np.all(np.isfinite(cov.reshape(len(cov), -1)), axis=1)
    nees[good] = np.einsum("ni,nij,nj->n", err[good], np.linalg.inv(cov[good]), err[good])
    return {"sq_vis": err[vis] ** 2, "sq_all": err[ok] ** 2, "rot_vis": rot_angle_deg(tr.R_L_B[vis], truth.R_L_B[vis]),
            "nees": nees, "vis": vis, "time": seconds}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--pixel-sigma", type=float, default=0.5)
    ap.add_argument("--lag", type=float, default=2.0)
    args = ap.parse_args(argv)

    sim_cfg = load_sim_config("thesis_sim").replace(detection__pixel_sigma=args.pixel_sigma)
    base = load_smoother_config()
    try:
        import ukf_baseline
        ukf_cfg = ukf_baseline.load_ukf_config()
    except ImportError:
        ukf_baseline = None
    runs: dict[str, list] = {}
    t0 = time.perf_counter()
    for s in range(args.first_seed, args.first_seed + args.seeds):
        res = simulate(sim_cfg, seed=s)
        if ukf_baseline is not None:
            runs.setdefault("ukf (thesis noise)", []).append(
                evaluate(timed(ukf_baseline.run_ukf, res.flight, ukf_cfg, progress=False), res.truth))
        for m in MODES:
            cfg = dataclasses.replace(base, measurement=dataclasses.replace(base.measurement, model=m))
            runs.setdefault(f"batch {m}", []).append(evaluate(timed(smooth, res.flight, cfg, progress=False), res.truth))
            runs.setdefault(f"fixed-lag {m}", []).append(
                evaluate(timed(smooth, res.flight, cfg, mode="fixed-lag", lag=args.lag, progress=False),
                         res.truth))
        cfg = dataclasses.replace(base, measurement=dataclasses.replace(base.measurement, model="thesis"),
                                  robust=dataclasses.replace(base.robust, kernel="none", gate_iterations=0))
        runs.setdefault("batch thesis, no robust", []).append(
            evaluate(timed(smooth, res.flight, cfg, progress=False), res.truth))
        print(f"seed {s} done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)

    n = args.seeds
    lo, hi = chi2_ppf(0.025, 3 * n) / n, chi2_ppf(0.975, 3 * n) / n
    print(f"\nSmoother accuracy: {n} simulated thesis flights (seeds {args.first_seed}..{args.first_seed + n - 1}), "
          f"corner noise {args.pixel_sigma} px, fixed lag {args.lag:g} s")
    print("RMSE in mm over frames with landmarks in view (all frames in brackets); orientation: RMS angle of "
          "R_L_B error, deg; NEES: position, seed-averaged per frame, then its mean over the frames with "
          f"landmarks and the share of those frames inside the 95 % band [{lo:.2f}, {hi:.2f}]")
    hdr = f"{'estimator':22s} {'X':>7s} {'Y':>7s} {'Z':>7s} {'3D':>7s} {'(3D all)':>9s} {'orient':>7s} {'NEES':>6s} {'in band':>8s} {'time/flight':>12s}"
    print(hdr)
    print("-" * len(hdr))
    table = {}
    for name, rs in runs.items():
        sq = np.concatenate([r["sq_vis"] for r in rs])
        sq_all = np.concatenate([r["sq_all"] for r in rs])
        rmse = np.sqrt(sq.mean(axis=0))
        rmse3 = float(np.sqrt(sq.sum(axis=1).mean()))
        rmse3_all = float(np.sqrt(sq_all.sum(axis=1).mean()))
        orient = float(np.sqrt(np.mean(np.concatenate([r["rot_vis"] for r in rs]) ** 2)))
        L = min(len(r["nees"]) for r in rs)
        nees = np.nanmean(np.stack([r["nees"][:L] for r in rs]), axis=0)
        vis = np.any(np.stack([r["vis"][:L] for r in rs]), axis=0)
        nees_mean = float(np.nanmean(nees[vis]))
        in_band = float(np.mean((nees[vis] >= lo) & (nees[vis] <= hi)))
        table[name] = dict(rmse=rmse, rmse3=rmse3, nees=nees_mean)
        t = np.nanmean([r["time"] for r in rs])
        print(f"{name:22s} {1e3 * rmse[0]:7.2f} {1e3 * rmse[1]:7.2f} {1e3 * rmse[2]:7.2f} {1e3 * rmse3:7.2f} "
              f"({1e3 * rmse3_all:7.2f}) {orient:7.3f} {nees_mean:6.2f} {100 * in_band:7.0f}% {t:10.2f} s")

    def ratio(a, b):
        return table[a]["rmse3"] / table[b]["rmse3"], table[a]["rmse"] / table[b]["rmse"]

    print("\nTargets (3D RMSE ratios over frames with landmarks; per-axis X/Y/Z in brackets):")
    checks = [("batch propagated", "batch thesis", 1 / 3, "batch propagated <= 1/3 batch thesis"),
              ("batch propagated", "batch thesis, no robust", 1 / 3, "  (thesis without kernel and gate)"),
              ("batch corners", "batch propagated", 0.9, "batch corners <= 0.9 batch propagated")]
    if "ukf (thesis noise)" in table:
        checks.append(("batch propagated", "ukf (thesis noise)", 0.5, "batch propagated <= 0.5 UKF"))
    for m in MODES:
        checks.append((f"fixed-lag {m}", f"batch {m}", 1.3, f"fixed-lag {m} <= 1.3 batch {m}"))
    for a, b, target, text in checks:
        r, per = ratio(a, b)
        print(f"  {text:42s} {r:6.3f}  [{per[0]:.2f} {per[1]:.2f} {per[2]:.2f}]  {'met' if r <= target else 'MISSED'}")
    nees = table["batch propagated"]["nees"]
    print(f"  {'batch propagated NEES inside [%.2f, %.2f]' % (lo, hi):42s} {nees:6.3f}  "
          f"{'met' if lo <= nees <= hi else 'MISSED'}")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s (shared machine: timings are noisy)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
