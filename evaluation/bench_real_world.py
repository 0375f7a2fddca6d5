"""Real-flight benchmark: each error source of a real flight alone and all together, for the
thesis UKF, the smoother without calibration and the default (self-calibrating) smoother.

Flights come from the simulator's real world (configs/world_real.yaml, fgloc.sim.World): two
trajectory / layout pairs (the thesis snake over the thesis layout; a lawnmower over a 4 x 4
grid), ``--seeds`` seeds each.  For every source (and "all", and "ideal") the same seeds are
flown, so a figure divided by the ideal world's is a ratio on the same flights.  Per estimator
and source it prints the 3-D position RMSE and mean |error| per L axis over the frames with
landmarks in view (mm), the ratio to the ideal world, the position NEES, the share of frames
whose truth lies inside 3 sigma per axis (ratio*: the ratio with the map's common placement
error taken out, which no flight can observe: the landmarks define L), and the smoother's calibration against the truth in
truth.yaml (time offset, misalignment - in all, its tilt and about the optical axis, with that
axis's error over its reported sigma - landmark offsets); then the time per flight as a share
of the flight's duration and the targets.

    python evaluation/bench_real_world.py [--seeds 10] [--pixel-sigma PX] [--workers 2]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fgloc.errors import FglocError                            # noqa: E402
from fgloc.frames import so3_exp, so3_log                      # noqa: E402
from fgloc.graph import load_smoother_config, smooth           # noqa: E402
from fgloc.sim import load_sim_config, load_world, simulate    # noqa: E402
from fgloc.stats import chi2_ppf                               # noqa: E402

#: One source at a time (names of fgloc.sim.World fields switched on together).
SOURCES = {
    "clock offset": ("time_offset",),
    "velocity latency": ("velocity_latency",),
    "placement": ("placement_sigma", "placement_yaw_sigma"),
    "mount": ("mount_error",),
    "attitude bias": ("attitude_bias_sigma",),
    "rolling shutter": ("readout_time", "exposure_time", "gyro_sigma"),
    "lens": ("lens",),
}
FLIGHTS = {
    "snake/thesis": {},
    "lawnmower/grid": {"trajectory__kind": "lawnmower", "layout__kind": "grid", "layout__n_landmarks": 16,
                       "layout__grid_columns": 4, "layout__spacing": 1.2},
}
ESTIMATORS = ("ukf", "smoother --no-calibration", "smoother (default)")


def _world(source: str, pixel_sigma):
    real = load_world("real")
    w = {"ideal": load_world("ideal"), "all": real}.get(source) or real.only(*SOURCES[source])
    if pixel_sigma is None:                  # every world sees and states the corners as the real one
        return dataclasses.replace(w, pixel_sigma=real.pixel_sigma, declared_pixel_sigma=real.declared_pixel_sigma)
    return dataclasses.replace(w, pixel_sigma=pixel_sigma, declared_pixel_sigma=pixel_sigma)


def _map_shift(flight, truth):
    """The map's common placement error (3,): true minus declared corner 0, averaged over the
    detections.  No flight can observe it (the landmarks define L); an estimate that follows
    the declared map is off by minus it."""
    true = {lm.id: np.asarray(lm.position, float) for lm in truth.landmarks.landmarks}
    ids = np.asarray(flight.detections.landmark_id)
    d = [true[lm.id] - np.asarray(lm.position, float) for lm in flight.landmarks.landmarks if lm.id in true]
    w = [np.sum(ids == lm.id) for lm in flight.landmarks.landmarks if lm.id in true]
    return np.average(np.array(d), axis=0, weights=np.array(w, float)) if sum(w) else np.zeros(3)


def _score(tr, truth, map_shift=None):
    k = np.searchsorted(truth.t, tr.t)
    err = tr.p_L - truth.p_L[k]
    vis = tr.landmarks_in_view > 0
    e, cov = err[vis], tr.position_cov[vis]
    e_gauge = e if map_shift is None else e + map_shift
    sig = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0, None))
    ok = np.all(np.isfinite(cov.reshape(len(cov), -1)), axis=1) & np.all(sig > 0, axis=1)
    nees = np.einsum("ni,nij,nj->n", e[ok], np.linalg.inv(cov[ok]), e[ok]) if ok.any() else np.array([np.nan])
    return {"rmse": float(np.sqrt(np.mean(np.sum(e**2, 1)))), "mae": np.mean(np.abs(e), 0),
            "rmse_gauge": float(np.sqrt(np.mean(np.sum(e_gauge**2, 1)))),
            "nees": float(np.mean(nees)), "cover": np.mean(np.abs(e[ok]) <= 3 * sig[ok], 0)}


def _calibration_errors(info, truth_cal):
    cal = info.get("calibration", {})
    out = {}
    if "time_offset_sigma" in cal:
        out["offset_ms"] = 1e3 * abs(cal["time_offset"] - truth_cal["time_offset"])
    if "camera_misalignment" in cal:
        d = so3_log(so3_exp(np.asarray(cal["camera_misalignment"])).T @ so3_exp(np.asarray(truth_cal["camera_misalignment"])))
        out["misalign_deg"] = float(np.degrees(np.linalg.norm(d)))
        # camera x, y: the tilt; camera z (the optical axis, near the vertical): the axis that
        # trades with O_LA; its error in units of the reported sigma
        out["tilt_deg"] = float(np.degrees(np.linalg.norm(d[:2])))
        out["vertical_deg"] = float(np.degrees(abs(d[2])))
        sig = cal.get("camera_misalignment_sigma")
        if sig:
            out["vertical_z"] = float(abs(d[2]) / max(float(sig[2]), 1e-12))
            out["vertical_sigma_deg"] = float(np.degrees(sig[2]))
    offs = cal.get("landmark_offsets")
    if offs and truth_cal.get("landmark_offsets"):
        tru = {str(k): np.asarray(v, float) for k, v in truth_cal["landmark_offsets"].items()}
        d = [np.asarray(v, float)[:2] - tru[k][:2] for k, v in offs.items() if k in tru]
        out["landmark_mm"] = 1e3 * float(np.sqrt(np.mean(np.sum(np.square(d), 1))))
    return out


def run_one(job):
    flight_name, source, seed, pixel_sigma = job
    import ukf_baseline
    cfg = load_sim_config().replace(**FLIGHTS[flight_name])
    res = simulate(cfg, seed=seed, world=_world(source, pixel_sigma))
    duration = float(res.truth.t[-1] - res.truth.t[0])
    base = load_smoother_config()
    out = {}
    for name in ESTIMATORS:
        t0 = time.perf_counter()
        try:
            if name == "ukf":
                tr = ukf_baseline.run_ukf(res.flight, ukf_baseline.load_ukf_config(), progress=False)
            else:
                tr = smooth(res.flight, base if name.endswith("(default)") else base.without_calibration(),
                            progress=False)
        except FglocError as exc:
            out[name] = {"failed": str(exc)[:120]}
            continue
        s = _score(tr, res.truth, _map_shift(res.flight, res.truth))
        s["time_share"] = (time.perf_counter() - t0) / duration
        if name != "ukf":
            s.update(_calibration_errors(tr.info, res.truth.calibration))
        out[name] = s
    return (flight_name, source, seed), out


def _median(rows, key):
    v = [r[key] for r in rows if key in r]
    return float(np.median(v)) if v else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--pixel-sigma", type=float, default=None,
                    help="corner noise of every world and what camera.yaml states, px (default: world_real.yaml's "
                    "pixel_sigma and declared_pixel_sigma)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--sources", default=",".join(["ideal", "all", *SOURCES]),
                    help="comma-separated: ideal, all and the source names")
    args = ap.parse_args(argv)
    sources = [s.strip() for s in args.sources.split(",")]
    if "ideal" not in sources:
        sources.insert(0, "ideal")
    jobs = [(f, src, s, args.pixel_sigma) for f in FLIGHTS for src in sources
            for s in range(args.first_seed, args.first_seed + args.seeds)]
    t0 = time.perf_counter()
    results = {}
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for i, (key, out) in enumerate(pool.map(run_one, jobs)):
            results[key] = out
            print(f"\r{i + 1}/{len(jobs)} flights", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    real = load_world("real")
    px = (real.pixel_sigma, real.declared_pixel_sigma) if args.pixel_sigma is None else (args.pixel_sigma,) * 2
    print(f"real-world benchmark: {args.seeds} seeds x {len(FLIGHTS)} flights x {len(sources)} worlds, "
          f"corner noise {px[0]:g} px, camera.yaml states {px[1]:g} px ({time.perf_counter() - t0:.0f} s)")
    ideal = {}
    for est in ESTIMATORS:
        for f in FLIGHTS:
            for s in range(args.first_seed, args.first_seed + args.seeds):
                r = results[(f, "ideal", s)].get(est, {})
                ideal[(est, f, s)] = r.get("rmse", np.nan)
    header = (f"{'world':<18}{'estimator':<28}{'RMSE mm':>9}{'x/y/z mean|e| mm':>20}{'ratio':>7}{'ratio*':>7}"
              f"{'NEES':>8}{'3sig cover x/y/z':>19}{'fail':>5}")
    targets = {}
    for f in FLIGHTS:
        print(f"\n== {f}")
        print(header)
        for src in sources:
            for est in ESTIMATORS:
                rows = [results[(f, src, s)][est] for s in range(args.first_seed, args.first_seed + args.seeds)]
                good = [r for r in rows if "rmse" in r]
                if not good:
                    print(f"{src:<18}{est:<28}{'failed':>9}")
                    continue
                ratio = np.median([r["rmse"] / ideal[(est, f, s)] for r, s in
                                   zip(rows, range(args.first_seed, args.first_seed + args.seeds)) if "rmse" in r])
                ratio_g = np.median([r["rmse_gauge"] / ideal[(est, f, s)] for r, s in
                                     zip(rows, range(args.first_seed, args.first_seed + args.seeds)) if "rmse" in r])
                mae = np.median([r["mae"] for r in good], axis=0) * 1e3
                cov = np.min([r["cover"] for r in good], axis=0) * 100
                print(f"{src:<18}{est:<28}{1e3 * _median(good, 'rmse'):>9.2f}{'/'.join(f'{v:.1f}' for v in mae):>20}"
                      f"{ratio:>7.2f}{ratio_g:>7.2f}{_median(good, 'nees'):>8.2f}{'/'.join(f'{v:.0f}' for v in cov):>19}"
                      f"{len(rows) - len(good):>5}")
                if est == "smoother (default)":
                    targets[(f, src)] = (ratio, mae, _median(good, "nees"), cov, good, ratio_g)
        print(f"\ncalibration against truth ({f}, default smoother; median [max] over seeds)")
        for src in sources:
            good = targets[(f, src)][4] if (f, src) in targets else []
            parts = []
            for key, unit in (("offset_ms", "ms"), ("misalign_deg", "deg"), ("tilt_deg", "deg"),
                              ("vertical_deg", "deg"), ("vertical_sigma_deg", "deg"), ("vertical_z", "sigma"),
                              ("landmark_mm", "mm")):
                v = [r[key] for r in good if key in r]
                if v:
                    label = {"vertical_sigma_deg": "its sigma", "vertical_z": "|error|/sigma"}.get(
                        key, key.split('_')[0])
                    parts.append(f"{label} {np.median(v):.3f} [{np.max(v):.3f}] {unit}")
            print(f"  {src:<18}" + ("; ".join(parts) if parts else "-"))
    print("\ntime per flight, share of the flight's duration (median [max]):")
    for est in ESTIMATORS:
        v = [r["time_share"] for out in results.values() for e, r in out.items() if e == est and "time_share" in r]
        print(f"  {est:<28}{100 * np.median(v):.2f} % [{100 * np.max(v):.2f} %]")
    lo, hi = chi2_ppf(0.025, 3), chi2_ppf(0.975, 3)
    print(f"\ntargets (default smoother, real world 'all'; NEES band for 3 dof {lo:.2f}..{hi:.2f} per frame):")
    for f in FLIGHTS:
        if (f, "all") not in targets:
            continue
        ratio, mae, nees, cov, _, ratio_g = targets[(f, "all")]
        print(f"  {f:<16} RMSE ratio to ideal {ratio:.2f} (<= 1.3; {ratio_g:.2f} without the map's common shift)  mean|e| {'/'.join(f'{v:.1f}' for v in mae)} mm "
              f"(<= 5)  NEES {nees:.2f}  3-sigma coverage min {'/'.join(f'{v:.0f}' for v in cov)} % (>= 97)")
        if (f, "ideal") in targets:
            print(f"  {'':<16} ideal world with calibration on vs off: see the 'ideal' rows (<= 1.05 x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
