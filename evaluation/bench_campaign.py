"""Campaign benchmark: many flights of one drone over one site, each solved alone, all solved
as one (``fgloc campaign``), and each with the true constants (the oracle).

Per seed a simulated campaign of ``--flights`` flights (``fgloc simulate --campaign``: one
real-flight world, one true map, lens and mount; per flight its own attitude bias, clock
offset and trajectory kind snake / lawnmower / cross / hover).  Per flight it prints the 3-D
position RMSE over the frames with landmarks in view, solo, in the campaign and with the true
lens and map (the oracle: camera.yaml's lens and landmarks.yaml's map replaced by the truth,
neither estimated; the time offset and misalignment still the flight's own), the ratios to the
oracle, and the campaign's position NEES (3 dof, its 95 % band for the frames averaged).  Per
campaign: the map's error (horizontal RMS over the sheets, the common shift that no flight can
observe removed and not) against the best single flight's, the lens's error in units of its
reported sigma, the time per campaign iteration against the sum of the flights' solo times
divided by the workers, and (first seed, first ``--exact-flights`` flights) the distributed
result against ONE GTSAM graph of those flights solved by ``gtsam.LevenbergMarquardtOptimizer``.

    python evaluation/bench_campaign.py [--seeds 5] [--flights 12] [--workers 2] [--duration S]
"""
from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fgloc.camera import INTRINSICS                                     # noqa: E402
from fgloc.campaign import load_campaign                                # noqa: E402
from fgloc.campaign.config import campaign_text                         # noqa: E402
from fgloc.campaign.executor import Executor                            # noqa: E402
from fgloc.campaign.run import run_campaign                             # noqa: E402
from fgloc.campaign.simulate import flight_name, simulate_campaign      # noqa: E402
from fgloc.campaign.solve import OUT_DIR, joint_graph, joint_solve, local_solution, prepare  # noqa: E402
from fgloc.graph import load_smoother_config, smooth                    # noqa: E402
from fgloc.stats import chi2_ppf                                        # noqa: E402


def _rmse(tr, truth, map_pose=None):
    """3-D RMSE over the frames with landmarks in view; ``map_pose`` (R, t) applied first."""
    k = np.searchsorted(truth.t, tr.t)
    vis = tr.landmarks_in_view > 0
    p = tr.p_L[vis] if map_pose is None else tr.p_L[vis] @ map_pose[0].T + map_pose[1]
    e = p - truth.p_L[k[vis]]
    return float(np.sqrt(np.mean(np.sum(e ** 2, 1))))


def _map_pose(res, est_offsets: dict):
    """(R (3, 3) about Z, t (3,)): the rigid motion taking the estimated map onto the true one
    (least squares over the sheets the flight saw, weighted by its detections; yaw and
    horizontal shift from the horizontal positions, vertical shift the mean).  No flight
    observes it - the landmarks define L, O_LA is each flight's own - so an estimate that
    follows its map is off by it: RMSE* applies it to the trajectory first."""
    true = res.truth.calibration["landmark_offsets"]
    declared = res.flight.landmarks.by_id()
    ids = np.asarray(res.flight.detections.landmark_id)
    P, Q, w = [], [], []
    for i in np.unique(ids):
        base = np.asarray(declared[int(i)].position, float)
        Q.append(base + np.asarray(true.get(int(i), true.get(str(int(i)), np.zeros(3))), float))
        P.append(base + np.asarray(est_offsets.get(str(int(i)), np.zeros(3)), float))
        w.append(float(np.sum(ids == i)))
    P, Q, w = np.array(P), np.array(Q), np.array(w) / np.sum(w)
    cp, cq = w @ P, w @ Q
    if len(P) < 2:
        return np.eye(3), cq - cp
    A = ((P - cp)[:, :2] * w[:, None]).T @ (Q - cq)[:, :2]
    U, _, Vt = np.linalg.svd(A)
    R2 = Vt.T @ np.diag([1.0, np.sign(np.linalg.det(Vt.T @ U.T))]) @ U.T
    R = np.eye(3)
    R[:2, :2] = R2
    return R, cq - R @ cp


def _trajectory(folder: Path):
    from fgloc.flight import read_trajectory_csv
    return read_trajectory_csv(folder / "trajectory.csv")


def _oracle(res, cfg):
    """The flight with the true lens and map, neither estimated."""
    tr = res.truth
    fl = res.flight
    flight = dataclasses.replace(fl, camera=dataclasses.replace(fl.camera, K=tr.camera.K, dist=tr.camera.dist),
                                 landmarks=dataclasses.replace(tr.landmarks, placement_sigma=None))
    c = dataclasses.replace(cfg, calibration=dataclasses.replace(
        cfg.calibration, intrinsics=dataclasses.replace(cfg.calibration.intrinsics, estimate=False)),
        refinement=dataclasses.replace(cfg.refinement, enabled=False))
    t0 = time.perf_counter()
    out = smooth(flight, c, progress=False)
    return _rmse(out, tr), time.perf_counter() - t0


def _map_error(offsets: dict, truth_offsets: dict, positions: dict | None = None) -> tuple[float, float]:
    """(horizontal RMS, the same with the common shift and yaw removed) of estimated minus true
    landmark offsets, m, over the landmarks estimated (``positions``: id -> declared position)."""
    ids = [i for i in offsets if int(i) in truth_offsets or i in truth_offsets]
    if not ids:
        return float("nan"), float("nan")
    d = np.array([np.asarray(offsets[i], float)[:2] - np.asarray(truth_offsets.get(int(i), truth_offsets.get(i)),
                                                                  float)[:2] for i in ids])
    raw = float(np.sqrt(np.mean(np.sum(d ** 2, 1))))
    if len(ids) < 3:
        return raw, float("nan")
    # the common shift and yaw taken out: the residual of the best 2-D rigid fit, small-angle
    base = np.array([np.asarray(positions[i], float)[:2] for i in ids]) if positions else np.zeros((len(ids), 2))
    c = base - base.mean(0)
    A = np.zeros((2 * len(ids), 3))
    A[0::2, 0], A[1::2, 1] = 1.0, 1.0
    A[0::2, 2], A[1::2, 2] = -c[:, 1], c[:, 0]
    x, *_ = np.linalg.lstsq(A, d.ravel(), rcond=None)
    g = (d.ravel() - A @ x).reshape(-1, 2)
    return raw, float(np.sqrt(np.mean(np.sum(g ** 2, 1))))


def one_campaign(seed, args, tmp: Path):
    root = tmp / f"seed{seed}"
    results = simulate_campaign(root, args.flights, seed=seed, duration=args.duration)
    cfg = load_smoother_config()
    t0 = time.perf_counter()
    run = run_campaign(load_campaign(root), cfg, workers=args.workers)
    wall = time.perf_counter() - t0
    s = run.summary
    rows = []
    camp_offsets = s["sites"]["site"]["landmark_offsets"]
    for res, row, solo in zip(results, s["per_flight"], run.solos):
        orc, orc_s = _oracle(res, cfg)
        n = int(np.sum(res.truth.t == res.truth.t))
        name = row["flight"]
        tr_c = _trajectory(root / name / "out" / "campaign")
        tr_s = _trajectory(root / OUT_DIR / "solo" / name / "smoother-batch")
        rows.append({"flight": name, "kind": res.truth.path.kind, "solo": row["solo_position_rmse"],
                     "campaign": row["campaign_position_rmse"], "oracle": orc, "nees": row["campaign_nees"],
                     "solo_g": _rmse(tr_s, res.truth, _map_pose(res, solo["calibration"].get("landmark_offsets", {}))),
                     "campaign_g": _rmse(tr_c, res.truth, _map_pose(res, camp_offsets)),
                     "frames": n, "solo_s": solo["solve_s"], "oracle_s": orc_s,
                     "chi2": row["shared_chi2"], "dof": row["shared_dof"], "disagrees": row["disagrees"]})
    truth_off = results[0].truth.calibration["landmark_offsets"]
    decl = {str(lm.id): lm.position for lm in results[0].flight.landmarks.landmarks}
    camp_map = _map_error(camp_offsets, truth_off, decl)
    # each flight's map against the campaign's over the same sheets (those the flight refined)
    solo_maps = []
    for solo in run.solos:
        own = solo["calibration"].get("landmark_offsets", {})
        solo_maps.append(_map_error(own, truth_off, decl) + _map_error(
            {i: camp_offsets[i] for i in own if i in camp_offsets}, truth_off, decl) + (len(own),))
    lens = s["drones"]["drone"]
    K, dist = results[0].truth.camera.K, results[0].truth.camera.dist
    true_lens = dict(zip(INTRINSICS, [K[0, 0], K[1, 1], K[0, 2], K[1, 2], *np.r_[dist, np.zeros(4)][:4]]))
    z = {k: (lens["intrinsics"][k] - true_lens[k]) / lens["intrinsics_sigma"][k] for k in INTRINSICS}
    it = np.asarray(s["iteration_s"], float)
    out = {"rows": rows, "map": camp_map, "solo_maps": solo_maps, "lens_z": z, "iteration_s": float(np.mean(it)),
           "solo_sum_s": float(sum(r["solo_s"] for r in rows)), "workers": s["workers"], "backend": s["backend"],
           "iterations": s["iterations"], "wall_s": wall, "computed": s["linearisations_computed"]}
    if seed == args.first_seed and args.exact_flights:
        out["exact"] = exact_check(root, results, args)
    shutil.rmtree(root, ignore_errors=True)
    return out


def exact_check(root: Path, results, args) -> dict:
    """The distributed solve of the first flights against one GTSAM graph of them."""
    import gtsam
    sub = root.parent / f"{root.name}-exact"
    sub.mkdir()
    n = min(args.exact_flights, len(results))
    for i in range(n):
        shutil.copytree(root / flight_name(i), sub / flight_name(i), ignore=shutil.ignore_patterns("out"))
    (sub / "campaign.yaml").write_text(campaign_text([flight_name(i) for i in range(n)]))
    cfg = load_smoother_config()
    cfg = dataclasses.replace(cfg, optimizer=dataclasses.replace(cfg.optimizer, relative_error_tol=1e-12,
                                                                 absolute_error_tol=1e-12, max_iterations=60))
    c = load_campaign(sub)
    with Executor(workers=args.workers) as ex:
        _, specs, layout, salt, _ = prepare(c, cfg, ex, sub / OUT_DIR)
        t0 = time.perf_counter()
        res = joint_solve(specs, layout, ex, cfg, salt)
        t_dist = time.perf_counter() - t0
    graph, start = joint_graph(specs, layout)
    p = gtsam.LevenbergMarquardtParams()
    p.setRelativeErrorTol(1e-12)
    p.setAbsoluteErrorTol(1e-12)
    p.setMaxIterations(100)
    t0 = time.perf_counter()
    sol = gtsam.LevenbergMarquardtOptimizer(graph, start, p).optimize()
    t_ref = time.perf_counter() - t0
    worst = 0.0
    for spec in specs:
        local = local_solution(spec, res.point)
        for key in local.keys():
            if chr(gtsam.Symbol(key).chr()) == "x":
                worst = max(worst, float(np.abs(local.atPose3(key).translation()
                                                - sol.atPose3(key).translation()).max()))
    shared = max(float(np.abs(res.shared[layout.slice(k)]
                              - (sol.atPoint3(k) if chr(gtsam.Symbol(k).chr()) == "l" else sol.atVector(k))).max())
                 for k in layout.keys)
    return {"flights": n, "position_m": worst, "shared": shared, "cost_rel": abs(res.cost - graph.error(sol))
            / graph.error(sol), "t_distributed": t_dist, "t_gtsam": t_ref}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--flights", type=int, default=12)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=None, help="seconds per flight (default: each path's own)")
    ap.add_argument("--exact-flights", type=int, default=4, help="flights of the exactness check (0: skip)")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    runs = []
    try:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            t0 = time.perf_counter()
            runs.append(one_campaign(seed, args, tmp))
            print(f"seed {seed}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"campaign benchmark: {args.seeds} seed(s) x {args.flights} flights, {args.workers} workers")
    print("RMSE over the frames with landmarks in view; * the estimated map's rigid motion (shift, yaw) taken out "
          "(unobservable)")
    print(f"{'seed':>4} {'flight':<10} {'kind':<10} {'solo mm':>8} {'camp mm':>8} {'oracle mm':>9} "
          f"{'solo/or':>7} {'camp/or':>7} {'solo*/or':>8} {'camp*/or':>8} {'NEES':>6} {'chi2/dof':>9}")
    allr = []
    for seed, run in zip(range(args.first_seed, args.first_seed + args.seeds), runs):
        for r in run["rows"]:
            allr.append(r)
            print(f"{seed:>4} {r['flight']:<10} {r['kind']:<10} {1e3 * r['solo']:>8.2f} {1e3 * r['campaign']:>8.2f} "
                  f"{1e3 * r['oracle']:>9.2f} {r['solo'] / r['oracle']:>7.2f} {r['campaign'] / r['oracle']:>7.2f} "
                  f"{r['solo_g'] / r['oracle']:>8.2f} {r['campaign_g'] / r['oracle']:>8.2f} "
                  f"{r['nees']:>6.2f} {r['chi2']:>5.1f}/{r['dof']:<3}" + (" DISAGREES" if r["disagrees"] else ""))
    ratio_c = np.array([r["campaign"] / r["oracle"] for r in allr])
    ratio_s = np.array([r["solo"] / r["oracle"] for r in allr])
    print(f"campaign / oracle RMSE: median {np.median(ratio_c):.2f}, max {ratio_c.max():.2f} (target <= 1.1); "
          f"solo / oracle: median {np.median(ratio_s):.2f}, max {ratio_s.max():.2f}")
    rc = np.array([r["campaign_g"] / r["oracle"] for r in allr])
    rs = np.array([r["solo_g"] / r["oracle"] for r in allr])
    print(f"campaign* / oracle: median {np.median(rc):.2f}, max {rc.max():.2f}; solo* / oracle: median "
          f"{np.median(rs):.2f}, max {rs.max():.2f}")
    by_kind = {}
    for r in allr:
        by_kind.setdefault(r["kind"], []).append((r["solo"] / r["oracle"], r["campaign"] / r["oracle"]))
    for k, v in by_kind.items():
        v = np.array(v)
        print(f"  {k:<10} solo/oracle median {np.median(v[:, 0]):.2f}, campaign/oracle median {np.median(v[:, 1]):.2f}")
    nees = np.array([r["nees"] for r in allr])
    n_avg = np.median([r["frames"] for r in allr])
    lo, hi = chi2_ppf(0.025, 3 * n_avg) / n_avg, chi2_ppf(0.975, 3 * n_avg) / n_avg
    print(f"campaign NEES per flight: median {np.median(nees):.2f}, share in the 95 % band "
          f"[{lo:.2f}, {hi:.2f}] {np.mean((nees >= lo) & (nees <= hi)):.2f} (3 expected; the band treats frames as "
          "independent, they are not)")
    for seed, run in zip(range(args.first_seed, args.first_seed + args.seeds), runs):
        raw, gauge = run["map"]
        solo = np.array(run["solo_maps"], float)     # own raw, own gauge, campaign raw, campaign gauge (same sheets), n
        best = int(np.nanargmin(solo[:, 1]))
        z = np.array(list(run["lens_z"].values()))
        print(f"seed {seed}: map error (all {len(run['rows'])} flights' sheets) {1e3 * raw:.2f} mm "
              f"({1e3 * gauge:.2f} without the common shift and yaw); best single flight ({int(solo[best, 4])} sheets) "
              f"{1e3 * solo[best, 0]:.2f} ({1e3 * solo[best, 1]:.2f}) vs the campaign on those sheets "
              f"{1e3 * solo[best, 2]:.2f} ({1e3 * solo[best, 3]:.2f}): ratio {solo[best, 2] / solo[best, 0]:.2f} "
              f"({solo[best, 3] / solo[best, 1]:.2f}) (target <= 0.5); lens |error| / sigma max {np.abs(z).max():.2f}, "
              f"within 2 sigma {np.mean(np.abs(z) <= 2):.2f} "
              f"({', '.join(f'{k} {v:+.1f}' for k, v in run['lens_z'].items())})")
        per_it = run["iteration_s"]
        ideal = run["solo_sum_s"] / max(run["workers"], 1)
        print(f"seed {seed}: {run['iterations']} iterations, {run['computed']} linearisations, "
              f"{per_it:.2f} s per iteration vs sum of solo solves / workers {ideal:.2f} s: ratio {per_it / ideal:.2f} "
              f"({run['backend']}, {run['workers']} workers; whole run {run['wall_s']:.0f} s)")
        if "exact" in run:
            e = run["exact"]
            print(f"exactness ({e['flights']} flights): distributed vs one GTSAM graph (LevenbergMarquardtOptimizer): "
                  f"positions max {e['position_m']:.2e} m, shared max {e['shared']:.2e}, cost rel {e['cost_rel']:.1e} "
                  f"(target <= 1e-6 m); {e['t_distributed']:.1f} s distributed vs {e['t_gtsam']:.1f} s GTSAM")
    return 0


if __name__ == "__main__":
    sys.exit(main())
