"""Run estimators on a flight folder, write their outputs (spec section 4) and the thesis's
accuracy table; and the demo: simulate the thesis flight, run every estimator available,
print Table 6.2.

The library calls behind ``fgloc ukf``, ``fgloc smooth`` (:func:`run_on_flight`) and
``fgloc demo`` (:func:`run_demo`).  The smoother is optional here:
:func:`available_estimators` finds ``fgloc.graph.smooth`` when it is importable.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from fgloc.atomic import write_text
from fgloc.evaluation.table import THESIS_TABLE_6_2, accuracy, format_table
from fgloc.flight import json_safe, write_estimator_outputs


def estimator_summary(trajectory, flight=None, accuracy_figures: dict | None = None) -> dict[str, Any]:
    """summary.json content (spec section 4) for one trajectory: the required keys and, with
    ground truth, the Table 6.2 figures under ``accuracy`` (beside ``thesis_table_6_2``).
    :func:`fgloc.flight.write_estimator_outputs` adds the estimator's ``info`` itself."""
    summary: dict[str, Any] = {
        "estimator": trajectory.estimator,
        "landmark_alignment_angle": float(trajectory.o_la),
        "landmark_alignment_sigma": float(trajectory.o_la_sigma),
        "frames": int(len(trajectory)),
        "frames_with_landmarks": int(trajectory.with_landmarks.sum()),
    }
    if flight is not None:
        summary["flight"] = str(flight.root)
    if accuracy_figures is not None:
        summary["accuracy"] = accuracy_figures
        summary["thesis_table_6_2"] = dict(THESIS_TABLE_6_2)
    return summary


def write_run(flight, trajectory, out_dir: str | Path) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Write ``trajectory`` (spec section 4) into ``out_dir`` with the Table 6.2 figures in
    summary.json when the flight has ground truth.  Returns (summary, accuracy or None)."""
    acc = accuracy(trajectory, flight.groundtruth) if flight.groundtruth is not None else None
    summary = estimator_summary(trajectory, flight, acc)
    write_estimator_outputs(trajectory, Path(out_dir), summary)
    return summary, acc


def write_plots(flight, trajectories, out_dir: str | Path, prefix: str = "") -> list[Path]:
    """The thesis's figures for ``trajectories`` (a list of Trajectory) as PNGs in
    ``out_dir``: ``xy.png`` (Fig. 6.8: XY with k-sigma ellipses over the landmarks),
    ``altitude.png`` (Fig. 6.9) and, with ground truth, ``errors_<estimator>.png``
    (Fig. 6.10/6.11a: per-axis error with k-sigma bands); k, the ellipse spacing, the dpi and
    the ground-truth tolerance from ``configs/evaluation.yaml`` (as the report).  Uses
    :mod:`fgloc.evaluation.plots` (matplotlib, Agg)."""
    from fgloc.evaluation import plots
    from fgloc.evaluation.metrics import evaluate_trajectory
    from fgloc.evaluation.settings import load_evaluation_config
    from fgloc.frames import quat_to_matrix

    cfg = load_evaluation_config()          # k sigma, ellipse spacing, dpi and tolerance of the report
    out_dir = Path(out_dir)
    gt = flight.groundtruth
    written = []
    ref = None if gt is None else (gt.t, gt.p_L)
    figures = [("xy.png", plots.plot_xy(trajectories, ref, flight.landmarks, cfg.ellipse_every, cfg.sigma_k)),
               ("altitude.png", plots.plot_altitude(trajectories, ref, cfg.sigma_k))]
    if gt is not None:
        R_ref = None if gt.q_L_B is None else quat_to_matrix(gt.q_L_B)
        for tr in trajectories:
            try:
                ev = evaluate_trajectory(tr, gt.t, gt.p_L, R_ref, max_dt=cfg.flight_max_dt)
            except ValueError:                    # no estimate time near the ground truth
                continue
            figures.append((f"errors_{tr.estimator}.png", plots.plot_axis_errors(ev, cfg.sigma_k)))
    for name, fig in figures:
        p = out_dir / f"{prefix}{name}"
        plots.save_figure(fig, p, dpi=cfg.figure_dpi)
        written.append(p)
    return written


# --------------------------------------------------------------------------- estimators
def _run_ukf(flight, progress: bool, ukf_config=None):
    from ukf_baseline import load_ukf_config, run_ukf
    return run_ukf(flight, ukf_config if ukf_config is not None else load_ukf_config(), progress=progress)


def available_estimators() -> dict[str, Callable]:
    """{output name: callable(flight, progress) -> Trajectory} of the estimators installed:
    always the thesis UKF; the factor-graph smoother (batch) when ``fgloc.graph`` provides
    ``smooth`` and ``load_smoother_config`` (the hook for helper-built smoothers)."""
    found: dict[str, Callable] = {"ukf": lambda flight, progress: _run_ukf(flight, progress)}
    try:
        from fgloc.graph import load_smoother_config, smooth   # optional: the smoother package
    except ImportError:
        return found

    def _smooth(flight, progress):
        return smooth(flight, load_smoother_config(), mode="batch", progress=progress)

    found["smoother-batch"] = _smooth
    return found


@dataclass(frozen=True)
class FlightRun:
    """What :func:`run_on_flight` did: the flight read, the trajectory, where it was written,
    its summary.json content and the Table 6.2 figures (None without ground truth)."""

    flight: Any
    trajectory: Any
    out_dir: Path
    summary: dict[str, Any]
    accuracy: dict[str, Any] | None


def run_on_flight(flight_dir: str | Path, estimate: Callable, out_dir: str | Path | None = None,
                  progress: bool = True, plots: bool = True, on_detect: Callable | None = None) -> FlightRun:
    """One estimator on one flight folder, as ``fgloc ukf`` and ``fgloc smooth`` run it.

    Detection first when the flight has images but no current detections.csv
    (:func:`fgloc.vision.pipeline.ensure_detections`; ``on_detect`` gets its report), then
    ``estimate(flight) -> Trajectory``, the spec's outputs in ``out_dir`` (default
    ``FLIGHT/out/<estimator>/``) and, with ``plots``, the figures of :func:`write_plots`.
    """
    from fgloc.flight import read_flight
    from fgloc.vision.pipeline import ensure_detections

    ensure_detections(flight_dir, progress=progress, on_report=on_detect)
    flight = read_flight(flight_dir)
    traj = estimate(flight)
    out = Path(out_dir) if out_dir is not None else Path(flight_dir) / "out" / traj.estimator
    summary, acc = write_run(flight, traj, out)
    if plots:
        write_plots(flight, [traj], out)
    return FlightRun(flight, traj, out, summary, acc)


@dataclass
class DemoResult:
    flight_dir: Path
    accuracy: dict[str, dict[str, Any]] = field(default_factory=dict)
    summaries: dict[str, dict[str, Any]] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    table: str = ""
    summary_path: Path | None = None
    plots: list[Path] = field(default_factory=list)
    ladder: list[dict[str, Any]] = field(default_factory=list)


def run_demo(out_dir: str | Path = "fgloc-demo", seed: int = 0, config: str | Path | None = None,
             progress: bool = True, estimators: dict[str, Callable] | None = None,
             echo: Callable[[str], None] | None = None, plots: bool = True,
             ladder_seeds: int = 3) -> DemoResult:
    """Simulate the thesis flight (``simulation:`` of ``config``, default
    ``configs/thesis_sim.yaml``) into ``out_dir``, read it back as any flight folder, run the
    estimators (default :func:`available_estimators`) writing ``out_dir/out/<name>/`` and
    ``out_dir/summary.json`` with Table 6.2 for each beside the thesis's figures, and (with
    ``plots``) the figures of :func:`write_plots` for all estimators in ``out_dir/plots/``.

    Then the ladder of :mod:`fgloc.ladder` on ``ladder_seeds`` seeds from ``seed`` (0: none):
    the thesis as stated, as implemented, and in a real flight's world, up to fgloc's default;
    its first seed's real-world flight is written to ``out_dir/real``.  An estimator that
    raises :class:`~fgloc.errors.FglocError` is reported in ``skipped``; the others still run.
    """
    from fgloc.config import config_path
    from fgloc.errors import FglocError
    from fgloc.flight import read_flight
    from fgloc.sim import load_sim_config, simulate, write_simulation
    from ukf_baseline import load_ukf_config

    echo = echo or (lambda s: None)
    out_dir = Path(out_dir)
    cfg_path = config_path(config if config is not None else "thesis_sim.yaml")
    sim_cfg = load_sim_config(cfg_path)
    echo(f"simulating the thesis flight (seed {seed}) into {out_dir}/")
    sim = simulate(sim_cfg, seed)
    write_simulation(sim, out_dir)
    flight = read_flight(out_dir)
    if estimators is None:
        estimators = available_estimators()
        ukf_cfg = load_ukf_config(cfg_path)
        estimators["ukf"] = lambda fl, pr: _run_ukf(fl, pr, ukf_cfg)
    result = DemoResult(flight_dir=out_dir)
    trajectories = []
    for name, run in estimators.items():
        echo(f"running {name} ...")
        try:
            traj = run(flight, progress)
        except FglocError as exc:
            result.skipped[name] = str(exc)
            echo(f"{name}: skipped ({exc})")
            continue
        trajectories.append(traj)
        summary, acc = write_run(flight, traj, out_dir / "out" / name)
        result.summaries[name] = summary
        if acc is not None:
            result.accuracy[name] = acc
    if plots and trajectories:
        result.plots = write_plots(flight, trajectories, out_dir / "plots")
    result.table = format_table(result.accuracy)
    if ladder_seeds:
        from fgloc.ladder import format_ladder, run_ladder
        echo(f"the ladder: the thesis as stated, as implemented and in a real flight ({ladder_seeds} seeds)")
        lad = run_ladder(out_dir, seeds=tuple(range(seed, seed + ladder_seeds)), echo=echo, progress=progress)
        result.ladder = lad.rows
        result.table += "\n\n" + format_ladder(lad.rows)
    demo_summary = {
        "flight": str(out_dir), "seed": int(seed), "config": str(cfg_path),
        "thesis_table_6_2": dict(THESIS_TABLE_6_2),
        "accuracy": result.accuracy, "skipped": result.skipped,
        "landmark_alignment_angle_true": float(sim.truth.o_la),
        "ladder": result.ladder,
        "estimators": {k: {kk: v[kk] for kk in ("landmark_alignment_angle", "landmark_alignment_sigma",
                                                  "frames", "frames_with_landmarks")}
                       for k, v in result.summaries.items()},
    }
    result.summary_path = write_text(out_dir / "summary.json", json.dumps(json_safe(demo_summary), indent=2) + "\n")
    return result
