"""Accuracy of the smoother through the two lens models, on the same simulated flights.

Simulated thesis flights (configs/thesis_sim.yaml, 0.5 px corner noise), once through the
plumb_bob Raspicam lens and once through an equidistant (fisheye) lens with the same focal
length; the batch smoother ("propagated" measurements) on each.  Prints, per lens, the mean
over seeds of the position RMSE on frames with landmarks in view, the detections per flight,
and the ratio equidistant / plumb_bob (target: at most 1.1, "as accurately").

    python evaluation/bench_lens_models.py [--seeds 5] [--duration 60]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fgloc.graph import SmootherConfig, smooth      # noqa: E402
from fgloc.sim import load_sim_config, simulate     # noqa: E402

FISHEYE = (-0.012, 0.006, -0.002, 0.0005)
TARGET_RATIO = 1.1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of flight (default 60)")
    args = ap.parse_args(argv)
    base = load_sim_config().replace(detection__pixel_sigma=0.5, duration=args.duration)
    lenses = {"plumb_bob": base,
              "equidistant": base.replace(camera__distortion_model="equidistant", camera__dist=FISHEYE)}
    rows = {name: [] for name in lenses}
    for seed in range(args.seeds):
        for name, cfg in lenses.items():
            res = simulate(cfg, seed=seed)
            tr = smooth(res.flight, SmootherConfig(), progress=False)
            vis = tr.landmarks_in_view > 0
            err = (tr.p_L - res.truth.p_L)[vis]
            rows[name].append((float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))), len(res.flight.detections.frame)))
    print(f"{'lens':<12} {'RMSE (mm)':>10} {'detections':>11}   over {args.seeds} seeds, {args.duration:g} s flights")
    mean = {}
    for name, r in rows.items():
        a = np.asarray(r)
        mean[name] = a[:, 0].mean()
        print(f"{name:<12} {1000 * mean[name]:10.2f} {a[:, 1].mean():11.0f}")
    ratio = mean["equidistant"] / mean["plumb_bob"]
    print(f"equidistant / plumb_bob RMSE: {ratio:.3f} (target <= {TARGET_RATIO}) "
          f"{'OK' if ratio <= TARGET_RATIO else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
