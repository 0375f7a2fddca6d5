"""Which of the thesis's implementation defects reproduce its Table 6.2?

Simulates the thesis flight (``simulation:`` of configs/thesis_sim.yaml) for N seeds and runs
the thesis UKF as stated (the shipped ``ukf:`` section) and with each defect switch of
:class:`ukf_baseline.config.ThesisDefects` alone, eq. 4.13 literally (``velocity: frame``),
landmark placement error in the world (sim side: the thesis says < 0.5 cm "will not impact
the localisation algorithm"), and candidate combinations, among them the preset
configs/thesis_as_implemented.yaml.  Prints per variant the Table 6.2 figures: mean over
seeds +- their standard deviation of the mean |error| X / Y / Z (cm) and yaw / pitch / roll
(deg) over the frames with landmarks in view, the ratio to Table 6.2's X and Y, and how many
seeds diverged (no result); ``fit`` is the geometric mean factor by which the X, Y, yaw,
pitch and roll figures differ from Table 6.2 (Z, which nothing stated explains, left out).

    python evaluation/thesis_defects.py [--seeds 10]
"""
from __future__ import annotations

import argparse
import dataclasses as dc

import numpy as np
from tqdm import tqdm

from fgloc.errors import FglocError
from fgloc.evaluation.table import COLUMNS, THESIS_TABLE_6_2, accuracy
from fgloc.sim import load_sim_config, simulate
from ukf_baseline import load_ukf_config, run_ukf
from ukf_baseline.config import ThesisDefects


def _defects(cfg, **kw):
    return dc.replace(cfg, defects=dc.replace(cfg.defects, **kw))


def variants(base):
    """{name: (ukf config, placement error sigma in m)}."""
    lag = dict(attitude_lag_frames=1)
    reuse = dict(reuse_sigma_points=True)
    return {
        "as stated (shipped)": (base, 0.0),
        "velocity: frame (eq. 4.13 literal)": (dc.replace(base, velocity="frame"), 0.0),
        "attitude one frame late": (_defects(base, **lag), 0.0),
        "sigma points reused (no eq. 6.25 re-draw)": (_defects(base, **reuse), 0.0),
        "azimuth eq. 4.26 literal": (_defects(base, azimuth_eq_4_26=True), 0.0),
        "placement error 5 mm (world)": (base, 0.005),
        "lag + velocity frame": (dc.replace(_defects(base, **lag), velocity="frame"), 0.0),
        "lag + azimuth 4.26": (_defects(base, **lag, azimuth_eq_4_26=True), 0.0),
        "reuse + azimuth 4.26": (_defects(base, **reuse, azimuth_eq_4_26=True), 0.0),
        "lag + reuse": (_defects(base, **lag, **reuse), 0.0),
        "lag + reuse + velocity frame": (dc.replace(_defects(base, **lag, **reuse), velocity="frame"), 0.0),
        "lag + reuse + placement 5 mm": (_defects(base, **lag, **reuse), 0.005),
        "lag + reuse + azimuth 4.26": (_defects(base, **lag, **reuse, azimuth_eq_4_26=True), 0.0),
        "preset thesis_as_implemented": (load_ukf_config("thesis_as_implemented"),
                                         load_sim_config("thesis_as_implemented").layout.placement_error_sigma),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    sim_cfg = load_sim_config()
    base = load_ukf_config()
    assert base.defects == ThesisDefects()
    keys = [k for k, _, _ in COLUMNS]
    runs = variants(base)
    sims: dict[float, list] = {}
    for _, place in runs.values():
        if place not in sims:
            cfg = dc.replace(sim_cfg, layout=dc.replace(sim_cfg.layout, placement_error_sigma=place))
            sims[place] = [simulate(cfg, seed=s) for s in range(args.seeds)]
    print(f"thesis flight, {args.seeds} seeds; mean over seeds +- std of the mean |error| over frames with landmarks")
    print(f"{'':44s}" + "".join(f"{lab:>16s}" for _, lab, _ in COLUMNS) + "   X/T6.2 Y/T6.2  fit")
    print(f"{'thesis Table 6.2':44s}" + "".join(f"{THESIS_TABLE_6_2[k]:16.3f}" for k in keys))
    bar = tqdm(total=len(runs) * args.seeds, desc="runs", leave=False)
    for name, (cfg, place) in runs.items():
        rows, failed = [], 0
        for res in sims[place]:
            try:
                traj = run_ukf(res.flight, cfg, progress=False)
            except FglocError:
                failed += 1
            else:
                a = accuracy(traj, res.flight.groundtruth)
                rows.append([a[k] if a[k] is not None else np.nan for k in keys])
            bar.update(1)
        rows = np.array(rows, float).reshape(-1, len(keys))
        m, s = (rows.mean(axis=0), rows.std(axis=0)) if len(rows) else (np.full(6, np.nan),) * 2
        fail = f"  ({failed} diverged)" if failed else ""
        ratio = m / np.array([THESIS_TABLE_6_2[k] for k in keys])
        fit = float(np.exp(np.mean(np.abs(np.log(ratio[[0, 1, 3, 4, 5]])))))     # all but Z (unexplained)
        tqdm.write(f"{name:44s}" + "".join(f"{mi:9.3f}+-{si:5.3f}" for mi, si in zip(m, s))
                   + f"   {ratio[0]:5.2f}  {ratio[1]:5.2f}  {fit:6.2f}{fail}")
    bar.close()
    print("units: cm (X, Y, Z), degrees (yaw, pitch, roll); X/T6.2, Y/T6.2: ratio to Table 6.2; fit: geometric "
          "mean of max(r, 1/r) over the ratios r of X, Y, yaw, pitch, roll (1 = Table 6.2 exactly)")


if __name__ == "__main__":
    main()
