"""The thesis, step by step: from its simulation as stated to fgloc's default on a real flight.

Each rung runs one estimator in one world and stands beside the thesis figure it answers:

1. the thesis UKF on the thesis's simulation as the thesis states it (Table 6.2);
2. the thesis UKF with the defects its implementation most likely had
   (``configs/thesis_as_implemented.yaml``; Table 6.2);
3. the thesis UKF in the real-flight world (``configs/world_real.yaml``: clock offset,
   placement, mount, attitude bias, rolling shutter, lens; Table 7.1);
4. the smoother without calibration in that world (Table 7.1);
5. fgloc's default, the self-calibrating smoother, in that world (Table 7.1);
6. the same estimate scored against an RTK receiver's noisy view of the path, as the
   thesis's Table 7.1 was (Table 7.1).

Figures are mean |error| per L axis (cm) and of yaw / pitch / roll (deg) over the frames with
landmarks in view, averaged over the seeds run (:func:`fgloc.evaluation.table.accuracy`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from fgloc.evaluation.table import THESIS_TABLE_6_2, THESIS_TABLE_7_1, accuracy


@dataclass(frozen=True)
class Rung:
    """One row of the ladder: its name, world, estimator, whether it is fgloc's default, the
    thesis table it answers and one line on why it differs from it."""

    name: str
    world: str
    estimator: str
    default: bool
    thesis_table: str
    why: str


RUNGS = (
    Rung("thesis UKF as stated", "thesis-as-stated", "ukf", False, "6.2",
         "the noise the thesis states (C = 1.5e-8, perfect placement) is 10-100x smaller than its own table"),
    Rung("thesis UKF as implemented", "thesis-as-implemented", "ukf", False, "6.2",
         "attitude one frame late + eq. 4.13 literally: Table 6.2's X, Y and Y > X; its Z stays unexplained"),
    Rung("thesis UKF", "real", "ukf", False, "7.1",
         "a real flight's clock offset, placement, mount, attitude bias, rolling shutter and lens: centimetres"),
    Rung("smoother, no calibration", "real", "smoother-batch-uncalibrated", False, "7.1",
         "a factor graph alone cannot remove constant errors: it rejects the detections they spoil"),
    Rung("fgloc default", "real", "smoother-batch", True, "7.1",
         "time offset, misalignment, landmarks, lens and rolling shutter calibrated from the flight itself"),
    Rung("fgloc default vs RTK reference", "real-rtk-reference", "smoother-batch", True, "7.1",
         "the same estimate against an RTK receiver (1.1 / 1.1 / 3.2 cm): the reference's own noise dominates"),
)

_TABLES = {"6.2": THESIS_TABLE_6_2, "7.1": THESIS_TABLE_7_1}


@dataclass
class LadderResult:
    """rows : the summary.json ``ladder`` entries; per_seed : {rung name: [accuracy dict per
    seed]}; flights : {world: flight folder written (the first seed)}."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    per_seed: dict[str, list[dict]] = field(default_factory=dict)
    flights: dict[str, Path] = field(default_factory=dict)


def _estimators():
    from fgloc.graph import load_smoother_config, smooth
    from ukf_baseline import load_ukf_config, run_ukf
    smoother = load_smoother_config()
    return {
        ("thesis-as-stated", "ukf"): lambda fl: run_ukf(fl, load_ukf_config("thesis_as_stated"), progress=False),
        ("thesis-as-implemented", "ukf"): lambda fl: run_ukf(fl, load_ukf_config("thesis_as_implemented"),
                                                             progress=False),
        ("real", "ukf"): lambda fl: run_ukf(fl, load_ukf_config("thesis_as_stated"), progress=False),
        ("real", "smoother-batch-uncalibrated"): lambda fl: smooth(fl, smoother.without_calibration(),
                                                                   progress=False),
        ("real", "smoother-batch"): lambda fl: smooth(fl, smoother, progress=False),
    }


def _mean(dicts: list[dict], key: str) -> float:
    v = [d[key] for d in dicts if d.get(key) is not None and np.isfinite(d[key])]
    return float(np.mean(v)) if v else float("nan")


def run_ladder(out_dir: str | Path | None = None, seeds=(0,), echo: Callable[[str], None] | None = None,
               progress: bool = True) -> LadderResult:
    """Run every rung on each seed's thesis flight (the simulation of
    ``configs/thesis_sim.yaml``; the as-implemented rung with its preset's, the real rungs in
    the real world), and, with ``out_dir``, write the first seed's real-world flight folder
    (``out_dir/real``) with each estimator's outputs in ``out/<name>/``."""
    from tqdm import tqdm

    from fgloc.errors import FglocError
    from fgloc.flight import GroundTruth
    from fgloc.runs import write_run
    from fgloc.sim import load_sim_config, load_world, simulate, write_simulation

    echo = echo or (lambda s: None)
    est = _estimators()
    configs = {"thesis-as-stated": (load_sim_config("thesis_sim"), None),
               "thesis-as-implemented": (load_sim_config("thesis_as_implemented"), None),
               "real": (load_sim_config("thesis_sim"), load_world("real"))}
    result = LadderResult(per_seed={r.name: [] for r in RUNGS})
    jobs = [(s, w) for s in seeds for w in configs]
    bar = tqdm(jobs, desc="ladder", unit="flight", disable=not progress or None, leave=False)
    for seed, world in bar:
        cfg, w = configs[world]
        sim = simulate(cfg, seed=seed, world=w)
        flight = sim.flight
        folder = None
        if out_dir is not None and seed == seeds[0] and world == "real":
            folder = Path(out_dir) / "real"
            write_simulation(sim, folder)
            result.flights[world] = folder
        for rung in RUNGS:
            if rung.world != world and not (rung.world == "real-rtk-reference" and world == "real"):
                continue
            if rung.world == "real-rtk-reference":
                continue                                  # scored below from the default's trajectory
            try:
                traj = est[(world, rung.estimator)](flight)
            except FglocError as exc:
                echo(f"{rung.name} (seed {seed}): failed: {exc}")
                result.per_seed[rung.name].append({})
                continue
            result.per_seed[rung.name].append(accuracy(traj, flight.groundtruth))
            if folder is not None:
                write_run(flight, traj, folder / "out" / rung.estimator)
            if rung.default and sim.truth.reference is not None:
                ref = sim.truth.reference
                gt = GroundTruth(t=ref.t, p_L=ref.p_L, q_L_B=flight.groundtruth.q_L_B)
                result.per_seed["fgloc default vs RTK reference"].append(accuracy(traj, gt))
    for rung in RUNGS:
        accs = result.per_seed[rung.name]
        table = _TABLES[rung.thesis_table]
        result.rows.append({
            "name": rung.name, "world": rung.world, "estimator": rung.estimator, "default": rung.default,
            "mean_abs_cm": [_mean(accs, k) for k in ("x_cm", "y_cm", "z_cm")],
            "mean_abs_deg": [_mean(accs, k) for k in ("yaw_deg", "pitch_deg", "roll_deg")],
            "thesis_cm": [table["x_cm"], table["y_cm"], table["z_cm"]],
            "thesis_table": rung.thesis_table, "why": rung.why, "seeds": len(accs)})
    return result


def format_ladder(rows: list[dict]) -> str:
    """The ladder as a text table, each row beside its thesis figure and why it differs."""
    def cm(v):
        return "/".join("-" if not np.isfinite(x) else (f"{x:.2f}" if x < 10 else f"{x:.0f}") for x in v)

    lines = [f"{'':<2}{'rung':<32}{'world':<23}{'X/Y/Z cm':>17}{'yaw/pitch/roll deg':>21}   thesis (table)",
             "-" * 110]
    for r in rows:
        deg = "/".join("-" if not np.isfinite(x) else f"{x:.3f}" for x in r["mean_abs_deg"])
        lines.append(f"{'*' if r['default'] else ' ':<2}{r['name']:<32}{r['world']:<23}{cm(r['mean_abs_cm']):>17}"
                     f"{deg:>21}   {cm(r['thesis_cm'])} ({r['thesis_table']})")
        lines.append(f"{'':<4}{r['why']}")
    lines.append("* fgloc's default.  mean |error| over frames with landmarks in view; thesis Table 6.2 is its "
                 "simulation, Table 7.1 its flight tests (scored against an RTK receiver)")
    return "\n".join(lines)
