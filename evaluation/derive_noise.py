"""Derive the simulator's corner pixel noise and the UKF's angle sigmas.

The thesis (sections 4.3.1, 5.4) measured solvePnP's corner-0 vector with a stationary camera
at several distances (1-3 m) from one landmark, fitted sigma_R^2 = C R^4 and averaged C over
the distances: C = 1.5e-8 (eq. 5.3).  It does not state its azimuth / elevation variances.
This script repeats that experiment through the simulator's measurement chain
(fgloc.sim.noise: corners projected with the camera's distortion, Gaussian pixel noise,
IPPE + Levenberg-Marquardt PnP, RAE in the body frame):

1. run the study at a reference pixel sigma and solve for the pixel sigma giving C = 1.5e-8
   (C is proportional to pixel_sigma^2 for small noise);
2. re-run the study at that pixel sigma with fresh random numbers: the table of C and of the
   azimuth / elevation sigmas per distance, and their means (the UKF's constant sigmas);
3. check in flight: simulate the thesis flight (landmarks off-axis, body tilted) at that
   pixel sigma and compare every detection's RAE error with the model.

Usage:  python evaluation/derive_noise.py [--config configs/thesis_sim.yaml] [--n 4000]
Prints the tables; the values go into configs/thesis_sim.yaml (simulation.detection.
pixel_sigma, ukf.measurement.azimuth_sigma / elevation_sigma) by hand.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from fgloc.frames import camera_to_body
from fgloc.models import cartesian_to_rae, rae_residual
from fgloc.sim import load_sim_config, make_camera, simulate
from fgloc.sim.layouts import make_layout
from fgloc.sim.noise import pixel_sigma_for_range_c, pnp_noise_study

THESIS_C = 1.5e-8
DISTANCES = (1.0, 1.5, 2.0, 2.5, 3.0)


def _table(rows, title):
    print(title)
    print(f"  {'dist m':>6} {'R m':>7} {'sigma_R mm':>10} {'model mm':>9} {'C':>10} "
          f"{'sigma_az urad':>13} {'sigma_el urad':>13} {'n':>6}")
    for r in rows:
        print(f"  {r.distance:6.2f} {r.range_mean:7.3f} {1e3 * r.sigma_range:10.4f} "
              f"{1e3 * np.sqrt(THESIS_C) * r.range_mean**2:9.4f} {r.C:10.3e} "
              f"{1e6 * r.sigma_azimuth:13.2f} {1e6 * r.sigma_elevation:13.2f} {r.n:6d}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="thesis_sim.yaml")
    ap.add_argument("--n", type=int, default=4000, help="Monte Carlo samples per distance")
    ap.add_argument("--ref-sigma", type=float, default=0.05, help="reference pixel sigma for step 1")
    ap.add_argument("--flight-seeds", type=int, default=5)
    args = ap.parse_args(argv)

    cfg = load_sim_config(args.config)
    camera = make_camera(cfg.camera)
    obj = make_layout(cfg.layout).corners_own()
    t0 = time.perf_counter()

    # 1. solve for the pixel sigma
    ref = pnp_noise_study(camera, obj, DISTANCES, args.ref_sigma, args.n, rng=1)
    _table(ref, f"step 1: study at pixel_sigma = {args.ref_sigma} px (camera straight above the board centre)")
    sigma_px = pixel_sigma_for_range_c(ref, args.ref_sigma, THESIS_C)
    print(f"  mean C = {np.mean([r.C for r in ref]):.3e}  ->  pixel_sigma for C = {THESIS_C:g}: {sigma_px:.4f} px\n")

    # 2. verify with fresh random numbers, and the angle sigmas
    ver = pnp_noise_study(camera, obj, DISTANCES, sigma_px, args.n, rng=2)
    _table(ver, f"step 2: verification at pixel_sigma = {sigma_px:.4f} px")
    c = np.array([r.C for r in ver])
    az = float(np.mean([r.sigma_azimuth for r in ver]))
    el = float(np.mean([r.sigma_elevation for r in ver]))
    print(f"  mean C = {c.mean():.3e} (spread {100 * (c.max() - c.min()) / c.mean():.0f} % over 1-3 m; "
          f"thesis: ~10 %)")
    print(f"  azimuth sigma   = {az:.3e} rad ({np.degrees(az):.5f} deg), "
          f"spread {100 * np.ptp([r.sigma_azimuth for r in ver]) / az:.0f} %")
    print(f"  elevation sigma = {el:.3e} rad ({np.degrees(el):.5f} deg), "
          f"spread {100 * np.ptp([r.sigma_elevation for r in ver]) / el:.0f} %\n")

    # 3. in flight
    cfg_f = cfg.replace(detection__pixel_sigma=sigma_px)
    z = []
    for seed in range(args.flight_seeds):
        res = simulate(cfg_f, seed=100 + seed)
        cam = res.flight.camera
        rae_m = cartesian_to_rae(camera_to_body(res.flight.detections.p_C, cam.R_body_camera, cam.t_body_camera))
        rae_t = cartesian_to_rae(camera_to_body(res.truth.p_C_true, cam.R_body_camera, cam.t_body_camera))
        d = rae_residual(rae_m, rae_t)
        z.append(np.column_stack([d[:, 0] / (np.sqrt(THESIS_C) * rae_t[:, 0] ** 2), d[:, 1] / az, d[:, 2] / el,
                                  rae_t[:, 0]]))
    z = np.concatenate(z)
    print(f"step 3: thesis flight, {args.flight_seeds} seeds, {len(z)} detections "
          f"(range {z[:, 3].min():.2f}-{z[:, 3].max():.2f} m), errors normalised by the model sigmas")
    print(f"  {'':>10} {'mean':>7} {'std':>7} {'|z|>3 %':>8}")
    for i, name in enumerate(("range", "azimuth", "elevation")):
        print(f"  {name:>10} {z[:, i].mean():7.3f} {z[:, i].std():7.3f} {100 * np.mean(np.abs(z[:, i]) > 3):8.2f}")
    corr = np.corrcoef(z[:, :3].T)
    print(f"  correlations: R-az {corr[0, 1]:+.2f}  R-el {corr[0, 2]:+.2f}  az-el {corr[1, 2]:+.2f}")
    print(f"\n(done in {time.perf_counter() - t0:.1f} s; machine shared with other jobs)")
    print(f"\nconfigs/thesis_sim.yaml:  simulation.detection.pixel_sigma: {sigma_px:.3f}"
          f"   ukf.measurement.azimuth_sigma: {az:.2e}   elevation_sigma: {el:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
