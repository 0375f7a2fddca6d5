"""Speed benchmark of the factor-graph smoother; figures printed, not a test.

A 1500-frame flight (5 min at 5 Hz hovering/drifting over a 4 x 4 grid of sheets 1.2 m apart at
3 m, about 4 landmarks per frame; in the real-flight world by default) and a 300-frame one
(1 min) of the same kind:

- batch smoother time, calibration on, for 1500 frames (target <= 3 % of the flight's 300 s,
  i.e. 9 s) and the growth time(1500) / time(300) (target <= 6, linear);
- fixed-lag (2 s lag) update time per frame: p95 (target <= 10 ms) and flatness: p95 of the
  last 300 frames <= 1.3 x p95 of frames 100-400;
- the UKF's time on the same flight and the smoother / UKF ratio;
- with ``--compare-backends``, the batch solve with ``optimizer.backend: gtsam`` as well.

Run it when the machine is idle, and read the figures as upper bounds.

    python evaluation/bench_smoother_speed.py [--repeat 1] [--compare-backends] [--world real]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fgloc.graph import load_smoother_config, smooth          # noqa: E402
from fgloc.sim import load_sim_config, load_world, simulate   # noqa: E402


def flight(hover_time: float, seed: int, world=None):
    cfg = load_sim_config("thesis_sim").replace(
        layout__kind="grid", layout__n_landmarks=16, layout__grid_columns=4, layout__spacing=1.2,
        trajectory__kind="hover", trajectory__hover_time=hover_time, trajectory__hover_radius=0.5,
        detection__pixel_sigma=0.5)
    return simulate(cfg, seed=seed, world=world)


def best_time(fn, repeat):
    out, best = None, np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="runs per timing; the best is kept")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--compare-backends", action="store_true",
                    help="also time optimizer.backend: gtsam (gtsam.LevenbergMarquardtOptimizer; ~1 min more)")
    ap.add_argument("--world", default="real", help="the flights' world: ideal, real (default) or a world file")
    args = ap.parse_args(argv)
    cfg = load_smoother_config()                     # calibration on: the default
    world = load_world(args.world)
    long_, short = flight(290.0, args.seed, world), flight(49.0, args.seed, world)
    n_long, n_short = len(long_.truth.t), len(short.truth.t)
    dur = float(long_.truth.t[-1] - long_.truth.t[0])
    lpf = len(long_.flight.detections.frame) / n_long
    print(f"flights: {n_long} frames ({dur:.0f} s, {lpf:.2f} landmarks per frame) and {n_short} frames")

    tb_long, t_long = best_time(lambda: smooth(long_.flight, cfg, progress=False), args.repeat)
    tb_short, t_short = best_time(lambda: smooth(short.flight, cfg, progress=False), args.repeat)
    held = tb_long.info["calibration"]               # the fixed-lag smoother holds the batch run's calibration
    tf, t_fl = best_time(lambda: smooth(long_.flight, cfg, mode="fixed-lag", lag=2.0, progress=False,
                                        calibration=held), args.repeat)
    upd = 1e3 * np.asarray(tf.info["frame_s"])          # all per-frame work: gate, update, marginal out
    isam = 1e3 * np.asarray(tf.info["update_s"])        # the iSAM2 update alone
    p95 = float(np.percentile(upd, 95))
    p95_early = float(np.percentile(upd[100:400], 95))
    p95_late = float(np.percentile(upd[-300:], 95))
    try:
        import ukf_baseline
        ucfg = ukf_baseline.load_ukf_config()
        _, t_ukf = best_time(lambda: ukf_baseline.run_ukf(long_.flight, ucfg, progress=False), args.repeat)
    except ImportError:
        t_ukf = float("nan")

    def row(name, value, target, ok):
        print(f"  {name:52s} {value:>14s}   target {target:>10s}   {'met' if ok else 'MISSED'}")

    print(f"\nSmoother speed, calibration on, world {world.name} (wall clock):")
    for nf, tb, tt in ((n_long, tb_long, t_long), (n_short, tb_short, t_short)):
        i = tb.info
        print(f"  batch {nf} frames: total {tt:.2f} s = build {i['build_s']:.2f} (incl. initialisation) + solve "
              f"{i['solve_s']:.2f} (LM iterations {i['lm_iterations']}, {i['rejected']} gated out) + covariances "
              f"{i['covariance_s']:.2f} s")
    row(f"batch, {n_long} frames, share of the flight's {dur:.0f} s", f"{100 * t_long / dur:.2f} %", "<= 3 %",
        t_long <= 0.03 * dur)
    row(f"batch time({n_long}) / time({n_short})", f"{t_long / t_short:.2f}", "<= 6", t_long / t_short <= 6)
    row("fixed-lag (2 s) per-frame time p95", f"{p95:.2f} ms", "<= 10 ms", p95 <= 10)
    row("fixed-lag p95 last 300 / p95 frames 100-400", f"{p95_late / p95_early:.2f}", "<= 1.3",
        p95_late <= 1.3 * p95_early)
    print(f"  fixed-lag: p50 {np.percentile(upd, 50):.2f} ms, p95 frames 100-400 {p95_early:.2f} ms, "
          f"last 300 {p95_late:.2f} ms, max {upd.max():.1f} ms; whole run {t_fl:.2f} s")
    print(f"  (iSAM2 update alone: p50 {np.percentile(isam, 50):.2f} ms, p95 {np.percentile(isam, 95):.2f} ms; "
          "per-frame time adds the gate and the marginal of the frame leaving the window)")
    print(f"  UKF on the {n_long}-frame flight: {t_ukf:.2f} s; batch smoother / UKF = {t_long / t_ukf:.2f}, "
          f"fixed-lag / UKF = {t_fl / t_ukf:.2f}")
    if args.compare_backends:
        import dataclasses
        gcfg = dataclasses.replace(cfg, optimizer=dataclasses.replace(cfg.optimizer, backend="gtsam"))
        for nf, res, tb in ((n_short, short, tb_short), (n_long, long_, tb_long)):
            tg, _ = best_time(lambda: smooth(res.flight, gcfg, progress=False), 1)
            same = float(np.abs(tg.p_L - tb.p_L).max())
            print(f"  batch solve, {nf} frames: backend python {tb.info['solve_s']:.2f} s, gtsam "
                  f"{tg.info['solve_s']:.2f} s ({tg.info['solve_s'] / tb.info['solve_s']:.1f}x); "
                  f"positions differ by {same:.1e} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
