"""Misread landmark ids: the thesis UKF (without and with its gate), the batch smoother and the
fixed-lag smoother at 10 / 30 / 50 % wrong ids.

Simulates the thesis flight (configs/thesis_sim.yaml) for N seeds, reassigns about 10 / 30 /
50 % of the detections' landmark ids to other ids of the map (seeded,
:func:`fgloc.evaluation.outliers.reassign_landmark_ids`) and runs every estimator on the clean
and the corrupted flights.  Per rate and estimator it prints the 3-D position RMSE over the
frames with landmarks (mm; median and worst seed), its ratio to the same seed's clean flight
(median and worst), the fixed-lag smoother's ratio to the batch smoother on the same flight,
the position NEES, the wrong ids the smoother re-identified (correctly / wrongly), the rows
gated out, the seeds that warned and the runs that failed; then the targets.

    python evaluation/bench_outliers.py [--seeds 10] [--workers 2] [--gate 16.27]
"""
from __future__ import annotations

import argparse
import dataclasses as dc
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fgloc.errors import FglocError                                   # noqa: E402
from fgloc.evaluation.outliers import reassign_landmark_ids           # noqa: E402
from fgloc.graph import load_smoother_config, smooth                  # noqa: E402
from fgloc.sim import load_sim_config, simulate                       # noqa: E402
from ukf_baseline import load_ukf_config, run_ukf                     # noqa: E402

SHARES = (0.0, 0.1, 0.3, 0.5)
ESTIMATORS = ("ukf (thesis, no gate)", "ukf --gate", "smoother batch", "smoother fixed-lag")


def _score(tr, truth) -> dict:
    k = np.searchsorted(truth.t, tr.t)
    vis = tr.landmarks_in_view > 0
    e = (tr.p_L - truth.p_L[k])[vis]
    cov = tr.position_cov[vis]
    ok = np.all(np.isfinite(cov.reshape(len(cov), -1)), axis=1)
    nees = np.einsum("ni,nij,nj->n", e[ok], np.linalg.inv(cov[ok]), e[ok]) if ok.any() else np.array([np.nan])
    return {"rmse": float(np.sqrt(np.mean(np.sum(e ** 2, 1)))), "nees": float(np.mean(nees)),
            "warned": bool(tr.info.get("warnings"))}


def run_seed(job):
    seed, gate = job
    sim = simulate(load_sim_config(), seed=seed)
    ukf = load_ukf_config()
    configs = {"ukf (thesis, no gate)": ukf, "ukf --gate": dc.replace(ukf, innovation_gate=gate)}
    smoother = load_smoother_config()
    out = {}
    for share in SHARES:
        det, changed = reassign_landmark_ids(sim.flight.detections, sim.flight.landmarks.by_id(), share,
                                             rng=10_000 + seed)
        flight = dc.replace(sim.flight, detections=det)
        for name in ESTIMATORS:
            try:
                if name.startswith("ukf"):
                    tr = run_ukf(flight, configs[name], progress=False)
                else:
                    tr = smooth(flight, smoother, mode="batch" if name.endswith("batch") else "fixed-lag",
                                progress=False)
            except FglocError as exc:
                out[(share, name)] = {"failed": str(exc)[:120]}
                continue
            s = _score(tr, sim.truth)
            if name.startswith("ukf"):
                s["gated"] = int(tr.info.get("updates_gated", 0))
            else:
                rows = np.asarray(tr.info.get("reidentified_rows", []), int)
                s["gated"] = int(tr.info.get("rejected", 0))
                s["wrong"] = int(changed.sum())
                # a re-identified row is right when it now names the landmark really seen
                relabel_ok = np.isin(rows, np.flatnonzero(changed))
                s["reid_ok"], s["reid_bad"] = int(relabel_ok.sum()), int((~relabel_ok).sum())
            out[(share, name)] = s
    return seed, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--gate", type=float, default=16.27, help="the UKF's innovation gate (chi2(3) at 99.9 %%)")
    args = ap.parse_args(argv)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    results = {}
    with ProcessPoolExecutor(args.workers) as ex:
        for seed, out in tqdm(ex.map(run_seed, [(s, args.gate) for s in seeds]), total=len(seeds),
                              desc="seeds", leave=False):
            results[seed] = out

    def fig(share, name, key):
        return np.array([results[s][(share, name)].get(key, np.nan) for s in seeds], float)

    print(f"misread landmark ids, thesis flight, {len(seeds)} seeds; 3-D RMSE over frames with landmarks")
    print(f"{'wrong':>5s}  {'estimator':22s} {'RMSE mm med [max]':>18s} {'x clean med [max]':>18s} "
          f"{'x batch med [max]':>18s} {'NEES':>7s} {'re-id ok/bad':>13s} {'gated':>6s} warned failed")
    worst = {}
    for share in SHARES:
        for name in ESTIMATORS:
            r = fig(share, name, "rmse")
            ratio = r / fig(0.0, name, "rmse")
            worst[(share, name)] = np.nanmax(ratio) if np.isfinite(ratio).any() else np.inf
            vs_batch = r / fig(share, "smoother batch", "rmse")
            failed = sum("failed" in results[s][(share, name)] for s in seeds)
            warned = int(np.nansum(fig(share, name, "warned")))
            reid = (f"{int(np.nansum(fig(share, name, 'reid_ok')))}/{int(np.nansum(fig(share, name, 'reid_bad')))}"
                    if not name.startswith("ukf") else "")
            vb = (f"{np.nanmedian(vs_batch):6.2f} [{np.nanmax(vs_batch):5.2f}]" if name.endswith("fixed-lag")
                  else "")
            print(f"{100 * share:4.0f}%  {name:22s} {np.nanmedian(r) * 1e3:8.2f} [{np.nanmax(r) * 1e3:7.2f}] "
                  f"{np.nanmedian(ratio):8.2f} [{np.nanmax(ratio):6.2f}] {vb:>18s} "
                  f"{np.nanmedian(fig(share, name, 'nees')):7.2f} {reid:>13s} "
                  f"{int(np.nansum(fig(share, name, 'gated'))):6d} {warned:4d}/{len(seeds):<3d} {failed:3d}")
    print("\ntargets (worst seed):")
    print(f"  ukf --gate, 10 %: {worst[(0.1, 'ukf --gate')]:.2f} x clean (<= 2)")
    print(f"  batch, 30 %: {worst[(0.3, 'smoother batch')]:.2f} x clean (<= 1.5); "
          f"50 %: {worst[(0.5, 'smoother batch')]:.2f} x clean (<= 2)")
    for share in (0.3, 0.5):
        vb = fig(share, "smoother fixed-lag", "rmse") / fig(share, "smoother batch", "rmse")
        print(f"  fixed-lag, {100 * share:.0f} %: {np.nanmax(vb):.2f} x batch (<= 1.5)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
