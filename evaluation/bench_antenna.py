"""Antenna-measurement benchmark: the test source's pose at the receiver's samples against the
simulator's true source, on simulated scan missions.

Site: a 4 x 4 grid of landmarks at 1 m (origin in WGS-84, O_LA 0.3 rad), the AUT near its
centre, the source 30 cm below the body with its dipole along the body's y axis.  Missions
from ``fgloc plan scan`` (the E and H cuts, and a raster), flown by the simulator
(``fgloc simulate --mission``: minimum-jerk legs, hovers) in the ideal world and in the real
world (configs/world_real.yaml; camera.yaml then declares the mount's ``mounting_sigma``),
``--seeds`` seeds each; the receiver samples at 50 Hz on its own UTC clock.  For each
mission and world it prints, over the samples between frames that saw landmarks:

- the 3-D position error between frames (the receiver's samples) against the error at the
  frames themselves (the same flight, the same code at the frame times): ratio, target <= 1.15;
- mean |error| of the source per AUT axis, mm (target <= 5 mm in the real world);
- mean |error| of theta and phi, mrad (target <= 1 mrad at 2.5 m; phi also as the arc
  sin(theta) |d phi|, the direction's own error: near the zenith phi itself is ill-defined),
  of psi, degrees (target <= 0.3 deg ideal; real: within its own sigma);
- the position NEES (mean, target 3; share of samples inside the 95 % chi-square(3) bound)
  and the 3-sigma coverage per axis and for theta, phi, psi (target >= 97 %);
- the body's yaw in trajectory.csv against the truth at the frames, degrees;
- what an omitted lever arm (declared zero while it is 30 cm) and an omitted dipole tilt
  (declared along y while it is tilted 10 deg) do to the source.

Then the time of 100 000 samples from a solved flight of ``--timing-minutes`` minutes.

    python evaluation/bench_antenna.py [--seeds 10] [--worlds ideal,real] [--missions cuts,raster]
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fgloc.antenna.files import Antenna, write_antenna                       # noqa: E402
from fgloc.antenna.mission import site_origin, write_mission                 # noqa: E402
from fgloc.antenna.scan import cut_mission, raster_mission                   # noqa: E402
from fgloc.antenna.simulate import simulate_mission, true_source             # noqa: E402
from fgloc.antenna.source import source_poses                                # noqa: E402
from fgloc.flight import write_landmarks                                     # noqa: E402
from fgloc.frames import matrix_to_euler_zyx                                 # noqa: E402
from fgloc.graph import load_smoother_config, smooth                         # noqa: E402
from fgloc.sim import load_sim_config, load_world                            # noqa: E402
from fgloc.stats import chi2_ppf                                             # noqa: E402
from fgloc.survey import grid_map                                            # noqa: E402

COLS = ("x", "y", "z", "r", "theta", "phi", "psi")
#: the real world's antenna.yaml declares 2 mm for the AUT's survey and the lever arm (and the
#: simulator draws the truth from them); the ideal world's declares them exact
ANTENNA_REAL = Antenna(aut_origin=np.array([1.6, 1.6, 0.0]), aut_yaw=0.0, aut_origin_sigma=0.002,
                       lever_arm=np.array([0.0, 0.0, -0.30]), lever_arm_sigma=0.002, axis=np.array([0.0, 1.0, 0.0]))
ANTENNA = replace(ANTENNA_REAL, aut_origin_sigma=0.0, lever_arm_sigma=0.0)
TILT = math.radians(10.0)
TARGETS = {"ratio": 1.15, "mean_mm_real": 5.0, "angle_mrad": 1.0, "psi_deg_ideal": 0.3, "coverage": 0.97}


def site(folder: Path):
    lm = replace(grid_map(4, 4, 1.0), origin_lla=np.array([-33.93, 18.86, 110.0]), o_la=0.3)
    write_landmarks(lm, folder / "landmarks.yaml")
    write_antenna(ANTENNA, folder / "antenna.yaml")
    origin, o_la = site_origin(lm)
    missions = {"cuts": cut_mission(ANTENNA, ("E", "H"), length=3.0, height=2.5, speed=0.5, hover=3.0),
                "raster": raster_mission(ANTENNA, 0.5, length=2.0, height=2.5, speed=0.5, hover=3.0)}
    files = {}
    for name, m in missions.items():
        files[name] = write_mission(folder / f"{name}.waypoints", m, origin, o_la)
    return folder / "landmarks.yaml", files


def wrap(e):
    e = np.array(e, float)
    e[:, 5] = (e[:, 5] + np.pi) % (2 * np.pi) - np.pi
    e[:, 6] = (e[:, 6] + np.pi / 2) % np.pi - np.pi / 2
    return e


def run_one(mission_file, landmarks_file, world_name, seed, sim_cfg, smoother_cfg):
    world = load_world(world_name)
    antenna = ANTENNA if world.is_ideal else ANTENNA_REAL
    sim = simulate_mission(mission_file, landmarks_file, sim_cfg, seed=seed, world=world, antenna=antenna)
    true_ant = sim.true_antenna
    res = sim.result
    flight = res.flight
    if world.mount_error > 0:                     # the user states how well the mount is known
        flight = replace(flight, camera=replace(flight.camera, mounting_sigma=world.mount_error / math.sqrt(3)))
    traj = smooth(flight, smoother_cfg, pose_pairs=True, progress=False)
    ts = sim.t_unix - sim.time_origin_unix
    keep = (ts >= traj.t[0]) & (ts <= traj.t[-1])
    ts, truth = ts[keep], sim.truth[keep]
    sp = source_poses(traj, flight.telemetry, flight.camera, antenna, ts, attitude_sigma=smoother_cfg.motion.attitude_sigma)
    est = np.column_stack([sp.values[c] for c in COLS])
    sig = np.column_stack([sp.values["sigma_" + c] for c in COLS])
    e = wrap(est - truth[:, :7])
    m = sp.in_view
    # the same code at the frames themselves
    seen = np.asarray(traj.landmarks_in_view) > 0
    tf = traj.t[seen]
    spf = source_poses(traj, flight.telemetry, flight.camera, antenna, tf, attitude_sigma=smoother_cfg.motion.attitude_sigma)
    ef = wrap(np.column_stack([spf.values[c] for c in COLS]) - true_source(res.truth, true_ant, tf)[:, :7])
    # NEES of the position
    inv = np.linalg.inv(sp.cov[m][:, :3, :3])
    nees = np.einsum("ni,nij,nj->n", e[m, :3], inv, e[m, :3])
    # omitted lever arm / dipole tilt
    sp0 = source_poses(traj, flight.telemetry, flight.camera, replace(antenna, lever_arm=np.zeros(3)), ts,
                       attitude_sigma=smoother_cfg.motion.attitude_sigma)
    e0 = wrap(np.column_stack([sp0.values[c] for c in COLS]) - truth[:, :7])
    tilted = replace(true_ant, axis=np.array([0.0, math.cos(TILT), math.sin(TILT)]))
    truth_t = true_source(res.truth, tilted, ts)
    e_tilt = wrap(est - truth_t[:, :7])
    # the body's yaw at the frames
    k_true = np.searchsorted(res.truth.t, traj.t)
    ok = (k_true < len(res.truth.t)) & np.isclose(res.truth.t[np.clip(k_true, 0, len(res.truth.t) - 1)], traj.t)
    yaw_true = matrix_to_euler_zyx(res.truth.R_L_B[k_true[ok]])[2]
    yaw_est = matrix_to_euler_zyx(traj.R_L_B[ok])[2]
    dyaw = np.degrees(np.abs((yaw_est - yaw_true + np.pi) % (2 * np.pi) - np.pi))
    return {
        "between_mm": 1000 * np.linalg.norm(e[m, :3], axis=1).mean(),
        "frames_mm": 1000 * np.linalg.norm(ef[:, :3], axis=1).mean(),
        "mean_mm": 1000 * np.abs(e[m, :3]).mean(axis=0),
        "sigma_mm": 1000 * sig[m, :3].mean(axis=0),
        "theta_phi_mrad": 1000 * np.abs(e[m, 4:6]).mean(axis=0),
        "phi_arc_mrad": 1000 * np.abs(np.sin(truth[m, 4]) * e[m, 5]).mean(),
        "psi_deg": math.degrees(np.abs(e[m, 6]).mean()),
        "psi_sigma_deg": math.degrees(np.median(sig[m, 6])),
        "psi_z": np.abs(e[m, 6]).mean() / np.median(sig[m, 6]),
        "nees": float(nees.mean()),
        "nees_in95": float(np.mean(nees <= chi2_ppf(0.95, 3))),
        "cover3": np.mean(np.abs(e[m]) <= 3 * sig[m], axis=0),
        "in_view": float(m.mean()),
        "range_m": float(np.median(est[m, 3])),
        "lever_omitted_mm": 1000 * np.abs(e0[m, :3]).mean(axis=0),
        "lever_omitted_nsig": float(np.abs(e0[m, 2]).mean() / sig[m, 2].mean()),
        "tilt_omitted_deg": math.degrees(np.abs(e_tilt[m, 6]).mean()),
        "yaw_deg": float(dyaw.mean()),
        "yaw_sigma_deg": float(np.degrees(np.nanmean(traj.attitude_sigma[ok, 2]))),
    }


def timing(minutes: float, smoother_cfg, n_samples: int = 100_000):
    """Seconds for ``n_samples`` samples from a solved hover-and-drift flight of ``minutes``."""
    from fgloc.sim import simulate
    cfg = load_sim_config("thesis_sim.yaml").replace(trajectory__kind="lawnmower", layout__kind="grid",
                                                       layout__n_landmarks=16, layout__grid_columns=4,
                                                       layout__spacing=1.0, duration=60.0 * minutes)
    res = simulate(cfg, seed=1)
    t0 = time.perf_counter()
    traj = smooth(res.flight, smoother_cfg, pose_pairs=True, progress=False)
    solve = time.perf_counter() - t0
    ts = np.linspace(traj.t[0], traj.t[-1], n_samples)
    t0 = time.perf_counter()
    source_poses(traj, res.flight.telemetry, res.flight.camera, ANTENNA, ts, attitude_sigma=smoother_cfg.motion.attitude_sigma)
    return time.perf_counter() - t0, solve, len(traj), traj.t[-1] - traj.t[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed0", type=int, default=1)
    ap.add_argument("--worlds", default="ideal,real")
    ap.add_argument("--missions", default="cuts,raster")
    ap.add_argument("--timing-minutes", type=float, default=10.0, help="0: skip the timing")
    args = ap.parse_args(argv)
    sim_cfg = load_sim_config("thesis_sim.yaml")
    scfg = load_smoother_config()
    with tempfile.TemporaryDirectory() as tmp:
        lm_file, missions = site(Path(tmp))
        for mission in args.missions.split(","):
            for world in args.worlds.split(","):
                rows = []
                for seed in range(args.seed0, args.seed0 + args.seeds):
                    rows.append(run_one(missions[mission], lm_file, world, seed, sim_cfg, scfg))
                report(mission, world, rows)
    if args.timing_minutes > 0:
        secs, solve, n, dur = timing(args.timing_minutes, scfg)
        print(f"\ntiming: 100000 samples from a solved {dur / 60:.1f}-minute flight ({n} frames): {secs:.2f} s "
              f"(target <= 5 s); the smoother with pose pairs took {solve:.1f} s")
    return 0


def report(mission, world, rows):
    def mean(key):
        return np.mean([r[key] for r in rows], axis=0)

    ratio = mean("between_mm") / mean("frames_mm")
    print(f"\n== {mission}, world {world}: {len(rows)} seeds, {100 * mean('in_view'):.0f} % of the samples between frames "
          f"with landmarks, median range {mean('range_m'):.2f} m")
    print(f"position error between frames {mean('between_mm'):.2f} mm, at the frames {mean('frames_mm'):.2f} mm: "
          f"ratio {ratio:.2f} (target <= {TARGETS['ratio']})")
    mm = mean("mean_mm")
    print(f"mean |error| x / y / z {mm[0]:.2f} / {mm[1]:.2f} / {mm[2]:.2f} mm (mean sigma "
          + " / ".join(f"{v:.2f}" for v in mean("sigma_mm")) + ")"
          + (f" (target <= {TARGETS['mean_mm_real']} mm)" if world != "ideal" else ""))
    tp = mean("theta_phi_mrad")
    print(f"theta / phi mean |error| {tp[0]:.3f} / {tp[1]:.3f} mrad, sin(theta) |phi error| (the direction's "
          f"azimuthal arc) {mean('phi_arc_mrad'):.3f} mrad (target <= {TARGETS['angle_mrad']} mrad); "
          f"psi {mean('psi_deg'):.3f} deg, median sigma {mean('psi_sigma_deg'):.3f} deg, |error| / sigma "
          f"{mean('psi_z'):.2f}" + (f" (target <= {TARGETS['psi_deg_ideal']} deg)" if world == "ideal" else
                                    " (target: within its sigma)"))
    cov = mean("cover3")
    print(f"position NEES mean {mean('nees'):.2f} (3 expected), {100 * mean('nees_in95'):.1f} % inside the 95 % "
          f"bound; 3-sigma coverage " + ", ".join(f"{c} {100 * v:.1f} %" for c, v in zip(COLS, cov))
          + f" (target >= {100 * TARGETS['coverage']:.0f} %)")
    lo = mean("lever_omitted_mm")
    print(f"lever arm declared zero: mean |error| x / y / z {lo[0]:.1f} / {lo[1]:.1f} / {lo[2]:.1f} mm "
          f"({mean('lever_omitted_nsig'):.0f} sigma in z); dipole tilt of {math.degrees(TILT):.0f} deg left out: "
          f"psi error {mean('tilt_omitted_deg'):.2f} deg")
    print(f"body yaw in trajectory.csv: mean |error| {mean('yaw_deg'):.3f} deg, mean sigma {mean('yaw_sigma_deg'):.3f} deg "
          f"(target <= 0.05 deg ideal)")


if __name__ == "__main__":
    sys.exit(main())
