"""``fgloc report``: the UKF and the smoother side by side, in the thesis's figures.

:func:`build_report` runs (or reuses, through :mod:`fgloc.runs`) the estimators on one flight
folder and writes into the output folder:

- ``report.html``: one self-contained file (every figure embedded as base64 PNG, inline CSS,
  no script, no link to another file), readable offline and wherever it is moved.  Its first
  section answers "thesis UKF or fgloc, how far apart, how sure": the UKF against the
  default smoother (the output of ``fgloc smooth``, ``FLIGHT/out/smoother-batch/``, or the
  report's batch run with the default measurement model), each in its own colour (UKF red,
  default smoother blue), errors in millimetres on axes fitted to the frames with landmarks
  in view and every statistic over those frames; then the calibration results and warnings
  of summary.json (spec section 5); then every other variant (an estimate found under two
  names, e.g. ``smoother-batch`` and ``smoother-batch-propagated``, shown once);
- the same figures as PNG files;
- ``metrics.csv`` (one row per estimator, scalar figures) and ``metrics.json`` (everything:
  per-estimator evaluation, residual statistics, rejections, Monte Carlo);
- the spec section 4 outputs of every estimator run here: in ``FLIGHT/out/<name>/`` (where
  ``fgloc ukf`` writes, so the next report reuses them) for the default output folder, else in
  ``OUT/estimators/<name>/``.

Estimators: ``ukf`` (``ukf_baseline.run_ukf_detailed``) and ``smoother-<mode>-<model>`` for
each smoother mode (``batch``, ``fixed-lag``) and landmark measurement model (``thesis``,
``propagated``, ``corners``) asked for (``fgloc.graph.smooth``).  An estimator whose module
is missing, or that raises a :class:`~fgloc.errors.FglocError`, is listed as skipped with
the reason; the report is written with the others.  Outputs already in
``FLIGHT/out/<name>/trajectory.csv`` are reused unless ``rerun``; any other estimator output
found there is included too (marked as reused).

Without ``groundtruth.csv`` the report shows the estimates, covariances, residuals and
rejections only and says so.  With ``runs`` > 0 on a simulated flight: Monte Carlo over
seeds of the simulation config, mean +- sd per metric and the average NEES against its
chi-square band.
"""
from __future__ import annotations

import base64
import csv
import dataclasses
import html
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from tqdm import tqdm

from fgloc.atomic import write_bytes, write_text
from fgloc.errors import FglocError
from fgloc.evaluation import metrics
from fgloc.evaluation.residuals import LandmarkResiduals, landmark_residuals
from fgloc.evaluation.settings import EvaluationConfig
from fgloc.evaluation.table import THESIS_TABLE_6_2, THESIS_TABLE_7_1
from fgloc.flight.outputs import json_safe
from fgloc.frames import quat_to_matrix, wrap_angle
from fgloc.runs import (MEASUREMENT_MODELS, SMOOTHER_MODES, EstimatorRun, collect_estimators, default_output,
                        estimator_names, make_runner)

# --------------------------------------------------------------------------- analysis
def _reference(flight):
    gt = flight.groundtruth
    if gt is None:
        return None
    R = None if gt.q_L_B is None else quat_to_matrix(np.asarray(gt.q_L_B, float))
    return np.asarray(gt.t, float), np.asarray(gt.p_L, float), R


def covariance_update_frame(ukf_run) -> int | None:
    """The frame index whose measurement update shrank the XY covariance the most (by the
    ratio of determinants), for thesis Fig. 7.6; None without updates."""
    counts = np.asarray(ukf_run.trajectory.landmarks_in_view)
    best, best_ratio = None, 1.0
    for k in np.flatnonzero(counts > 0):
        d0 = np.linalg.det(ukf_run.P_prior[k, :2, :2])
        d1 = np.linalg.det(ukf_run.P[k, :2, :2])
        if d0 > 0 and d1 > 0 and d0 / d1 > best_ratio:
            best, best_ratio = int(k), d0 / d1
    return best


def rejection_summary(run: EstimatorRun) -> dict[str, Any]:
    """What the estimator down-weighted or rejected: UKF gated updates and per-landmark NIS
    (normalised innovation squared, chi-square(3) when consistent); smoother counts from its
    ``info`` (keys about rejection, down-weighting, gating, outliers or robust kernels)."""
    out: dict[str, Any] = {}
    if run.ukf_run is not None and run.ukf_run.innovations:
        inn = run.ukf_run.innovations
        ids = sorted({int(i["landmark_id"]) for i in inn})
        per = []
        for lid in ids:
            mine = [i for i in inn if int(i["landmark_id"]) == lid]
            nis = np.array([float(i["mahalanobis"]) for i in mine])       # already y^T S^-1 y (ukf_baseline.ukf)
            per.append({"landmark_id": lid, "updates": len(mine), "rejected": sum(not i["applied"] for i in mine),
                        "mean_nis": float(np.mean(nis)) if nis.size else float("nan")})
        out["ukf_updates"] = per
        out["rejected_total"] = int(sum(p["rejected"] for p in per))
    keys = ("reject", "down", "gate", "gated", "outlier", "robust", "weighted")
    for k, v in (run.trajectory.info or {}).items():
        if any(s in k.lower() for s in keys):
            out[k] = v
    return out


def _mean_seen(values: np.ndarray, seen: np.ndarray) -> float:
    v = np.asarray(values, float)[np.asarray(seen, bool)]
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def same_trajectory(a, b, atol: float = 1e-6) -> bool:
    """Whether two trajectories are one estimate written twice (same frame times, positions
    within ``atol`` metres — the text round trip of trajectory.csv, not a different estimator)."""
    return (len(a) == len(b) and np.allclose(a.t, b.t, rtol=0.0, atol=1e-9)
            and np.allclose(a.p_L, b.p_L, rtol=0.0, atol=atol, equal_nan=True))


def default_smoother_names() -> tuple[str, ...]:
    """Names under which the default smoother's output appears, preferred first: the folder
    ``fgloc smooth`` writes (``smoother-batch``) and the report's own name for the batch
    smoother with the default measurement model."""
    try:
        from fgloc.graph import load_smoother_config
        model = load_smoother_config().measurement.model
    except (ImportError, FglocError, AttributeError):
        model = "auto"
    if model == "auto":                      # corners when the detections have them, else propagated
        return ("smoother-batch", "smoother-batch-auto", "smoother-batch-corners", "smoother-batch-propagated")
    return ("smoother-batch", f"smoother-batch-{model}")


def merge_duplicates(runs: dict[str, EstimatorRun], preferred: Sequence[str] = ()) -> tuple[dict[str, EstimatorRun], dict[str, list[str]]]:
    """Show each estimate once: of runs whose trajectories are the same
    (:func:`same_trajectory`), keep the first in ``preferred`` order (then the given order).
    Returns (kept runs in their original order, {kept name: [names merged into it]})."""
    order = sorted(runs, key=lambda n: (preferred.index(n) if n in preferred else len(preferred),
                                        list(runs).index(n)))
    kept: list[str] = []
    aliases: dict[str, list[str]] = {}
    for n in order:
        twin = next((k for k in kept if same_trajectory(runs[k].trajectory, runs[n].trajectory)), None)
        if twin is None:
            kept.append(n)
        else:
            aliases.setdefault(twin, []).append(n)
            if runs[twin].ukf_run is None and runs[n].ukf_run is not None:
                runs[twin].ukf_run = runs[n].ukf_run
    return {n: runs[n] for n in runs if n in kept}, aliases


def head_to_head(ukf_tr, smoother_tr) -> dict[str, Any] | None:
    """How far apart the two estimates are, over the frames both have with landmarks in view
    (matched by frame time): mean and largest |UKF - smoother| per L axis (mm), and each
    one's mean 1-sigma there (mm); None when they share no such frame."""
    t_a = np.asarray(ukf_tr.t, float)
    t_b = np.asarray(smoother_tr.t, float)
    ia = np.searchsorted(t_a, t_b)
    ok = ia < len(t_a)
    ok[ok] &= np.abs(t_a[ia[ok]] - t_b[ok]) < 1e-6
    ib = np.flatnonzero(ok)
    ia = ia[ok]
    seen = np.asarray(ukf_tr.with_landmarks, bool)[ia] & np.asarray(smoother_tr.with_landmarks, bool)[ib]
    if not seen.any():
        return None
    d = 1000.0 * (ukf_tr.p_L[ia[seen]] - smoother_tr.p_L[ib[seen]])
    return {"frames": int(seen.sum()),
            "mean_abs_diff_mm": [float(v) for v in np.mean(np.abs(d), axis=0)],
            "max_abs_diff_mm": [float(v) for v in np.max(np.abs(d), axis=0)],
            "ukf_sigma_mm": [float(v) for v in 1000.0 * np.mean(ukf_tr.position_sigma[ia[seen]], axis=0)],
            "smoother_sigma_mm": [float(v) for v in 1000.0 * np.mean(smoother_tr.position_sigma[ib[seen]], axis=0)],
            "t": t_b[ib], "diff_m": ukf_tr.p_L[ia] - smoother_tr.p_L[ib], "seen": seen,
            "sigma_ukf_m": ukf_tr.position_sigma[ia], "sigma_smoother_m": smoother_tr.position_sigma[ib]}


@dataclass
class EstimatorAnalysis:
    run: EstimatorRun
    evaluation: metrics.TrajectoryEvaluation | None
    residuals: LandmarkResiduals
    rejections: dict[str, Any]
    row: dict[str, Any]


def analyse(run: EstimatorRun, flight, cfg: EvaluationConfig) -> EstimatorAnalysis:
    """Evaluation against groundtruth (if any), residuals and rejections of one estimator."""
    tr = run.trajectory
    ref = _reference(flight)
    ev = None
    if ref is not None:
        try:
            ev = metrics.evaluate_trajectory(tr, ref[0], ref[1], ref[2], max_dt=cfg.flight_max_dt, interpolate=True)
        except ValueError:
            ev = None
    res = landmark_residuals(tr, flight.detections, flight.camera, flight.landmarks, cfg.residual_flag_sigma,
                             min_scale=cfg.residual_min_scale)
    rej = rejection_summary(run)
    row: dict[str, Any] = {
        "estimator": run.name, "source": run.source, "runtime_s": run.seconds,
        "frames": len(tr), "frames_with_landmarks": int(np.sum(tr.with_landmarks)),
        "o_la_deg": math.degrees(tr.o_la), "o_la_sigma_deg": math.degrees(tr.o_la_sigma),
        # over the frames with landmarks in view, as the errors (a prior before the first
        # landmark is no statement about the flight)
        **{f"mean_sigma_{ax}_cm": _mean_seen(100 * tr.position_sigma[:, i], tr.with_landmarks)
           for i, ax in enumerate("xyz")},
        "flagged_landmarks": " ".join(str(i) for i in res.flagged),
        "rejected": rej.get("rejected_total", ""),
    }
    if ev is not None:
        s = ev.summary
        mae = s["mae_xyz_with_landmarks"]
        sd = s["mean_sigma_xyz_with_landmarks"]
        row.update({"ape_rmse_cm": 100 * s["ape_rmse"],
                    "ape_rmse_with_landmarks_cm": 100 * s["ape_rmse_with_landmarks"],
                    "x_cm": 100 * mae[0], "y_cm": 100 * mae[1], "z_cm": 100 * mae[2],
                    "sd_x_cm": 100 * sd[0], "sd_y_cm": 100 * sd[1], "sd_z_cm": 100 * sd[2],
                    "inside_3sigma_x": s["share_inside_3sigma_xyz"][0],
                    "inside_3sigma_y": s["share_inside_3sigma_xyz"][1],
                    "inside_3sigma_z": s["share_inside_3sigma_xyz"][2],
                    "nees_mean": s["nees_mean"]})
        if "mae_rpy_deg_with_landmarks" in s:
            r = s["mae_rpy_deg_with_landmarks"]
            row.update({"roll_deg": r[0], "pitch_deg": r[1], "yaw_deg": r[2]})
    return EstimatorAnalysis(run, ev, res, rej, row)


# --------------------------------------------------------------------------- Monte Carlo
@dataclass(frozen=True)
class MonteCarlo:
    """What :func:`monte_carlo` found: ``summary`` (plain data, what metrics.json holds) and,
    for the figure, the first run's frame times ``t`` (n,) with the per-frame ANEES per
    estimator ``anees`` ({name: (n,)})."""

    summary: dict[str, Any]
    t: np.ndarray | None
    anees: dict[str, np.ndarray]


MC_METRICS = ("ape_rmse_cm", "x_cm", "y_cm", "z_cm", "sd_x_cm", "sd_y_cm", "sd_z_cm", "roll_deg", "pitch_deg",
              "yaw_deg", "nees_mean", "o_la_error_deg")


def monte_carlo(sim_config, runs: int, names: Sequence[str], cfg: EvaluationConfig, seed0: int = 1,
                ukf_config: str | Path | None = None, smoother_config: str | Path | None = None,
                progress: bool = True) -> MonteCarlo:
    """Simulate ``runs`` flights (seeds ``seed0 .. seed0 + runs - 1``), run each estimator,
    and summarise: per metric mean and sd over runs; per frame the average position NEES
    (ANEES) with the two-sided chi-square band of the average over the runs."""
    from fgloc.sim import simulate
    runners, skipped = {}, {}
    for n in names:
        try:
            runners[n] = make_runner(n, ukf_config, smoother_config)
        except FglocError as exc:
            skipped[n] = str(exc)
    per_run: dict[str, list[dict[str, float]]] = {n: [] for n in runners}
    nees_rows: dict[str, list[np.ndarray]] = {n: [] for n in runners}
    t_ref = None
    for i in tqdm(range(runs), desc="monte carlo", unit="run", disable=None if progress else True, leave=False):
        sim = simulate(sim_config, seed0 + i)
        flight = sim.flight
        for n, runner in list(runners.items()):
            try:
                tr, _ = runner(flight, False)
            except Exception as exc:  # noqa: BLE001 - as in collect_estimators
                skipped[n] = f"seed {seed0 + i}: {type(exc).__name__}: {str(exc).strip()[:200]}"
                runners.pop(n)
                continue
            tr = dataclasses.replace(tr, estimator=n)
            a = analyse(EstimatorRun(n, tr, "monte-carlo"), flight, cfg)
            row = {k: float(a.row[k]) for k in MC_METRICS if k in a.row and a.row[k] != ""}
            row["o_la_error_deg"] = math.degrees(float(wrap_angle(tr.o_la - sim.truth.o_la)))
            per_run[n].append(row)
            if a.evaluation is not None:
                q = np.full(len(tr), np.nan)
                q[a.evaluation.i_est] = a.evaluation.nees
                nees_rows[n].append(q)
                if t_ref is None:
                    t_ref = np.asarray(tr.t, float)
    band = metrics.chi2_interval(3, max(runs, 1), cfg.nees_confidence)
    out: dict[str, Any] = {"runs": runs, "seeds": [seed0, seed0 + runs - 1], "skipped": skipped,
                           "nees_band": list(band), "nees_dof": 3, "confidence": cfg.nees_confidence,
                           "estimators": {}}
    anees = {}
    for n, rows in per_run.items():
        if not rows:
            continue
        stats = {}
        for k in MC_METRICS:
            v = np.array([r.get(k, np.nan) for r in rows], float)
            stats[k] = {"mean": float(np.nanmean(v)) if np.isfinite(v).any() else float("nan"),
                        "sd": float(np.nanstd(v, ddof=1)) if np.isfinite(v).sum() > 1 else float("nan")}
        entry: dict[str, Any] = {"metrics": stats, "runs_completed": len(rows)}
        if nees_rows[n] and len({len(q) for q in nees_rows[n]}) == 1:
            Q = np.stack(nees_rows[n])
            a_n = np.nanmean(Q, axis=0)
            anees[n] = a_n
            ok = np.isfinite(a_n)
            entry["anees_mean"] = float(np.nanmean(a_n))
            entry["share_frames_in_band"] = float(np.mean((a_n[ok] >= band[0]) & (a_n[ok] <= band[1]))) if ok.any() else float("nan")
        out["estimators"][n] = entry
    return MonteCarlo(out, t_ref, anees)


# --------------------------------------------------------------------------- HTML
CSS = """
body { font-family: -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1100px;
       color: #222; line-height: 1.45; padding: 0 1em; }
h1 { font-size: 1.6em; border-bottom: 2px solid #c2185b; padding-bottom: .2em; }
h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: .8em 0; font-size: .85em; }
th, td { border: 1px solid #ccc; padding: .25em .55em; text-align: right; }
th { background: #f4f4f4; }
table.kv th { font-weight: normal; }
td.name, th.name { text-align: left; }
tr.thesis td { background: #fdf0f6; font-style: italic; }
tr.flag td { background: #ffe4e4; }
figure { margin: 1.2em 0; }
figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: .85em; color: #555; }
.note { background: #fff8d6; border-left: 4px solid #e0b000; padding: .6em 1em; }
.skip { color: #a00; }
code { background: #f4f4f4; padding: 0 .2em; }
"""


def _esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None or v == "":
        return "–"
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    try:
        f = float(v)
    except (TypeError, ValueError):
        return _esc(v)
    if not math.isfinite(f):
        return "–"
    return f"{f:.{digits}f}"


def _table(headers: Sequence[str] | None, rows: Sequence[Sequence[Any]], classes: Sequence[str] | None = None,
           name_cols: int = 1) -> str:
    """An HTML table; ``headers=None``: a two-column key / value table without a header row.
    Cells after the first ``name_cols`` are inserted as given (already escaped)."""
    if headers is None:
        body = "".join(f'<tr><th class="name" scope="row">{_esc(r[0])}</th>'
                       + "".join(f"<td>{c}</td>" for c in r[1:]) + "</tr>" for r in rows)
        return f'<table class="kv"><tbody>{body}</tbody></table>'
    head = "".join(f'<th class="name">{_esc(h)}</th>' if i < name_cols else f"<th>{_esc(h)}</th>"
                   for i, h in enumerate(headers))
    body = []
    for r, row in enumerate(rows):
        cls = f' class="{classes[r]}"' if classes and classes[r] else ""
        cells = "".join(f'<td class="name">{_esc(c)}</td>' if i < name_cols else f"<td>{c}</td>"
                        for i, c in enumerate(row))
        body.append(f"<tr{cls}>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


@dataclass
class Figure:
    file: str
    title: str
    caption: str
    png: bytes
    first_screen: bool = False          # shown in the report's first section


@dataclass
class ReportResult:
    out_dir: Path
    html_path: Path
    figures: list[Figure]
    metrics: dict[str, Any]
    skipped: dict[str, str] = field(default_factory=dict)


def _truth(flight_dir: Path | None) -> dict[str, Any] | None:
    if flight_dir is None or not (flight_dir / "truth.yaml").is_file():
        return None
    from fgloc.config import load_yaml
    try:                                     # the simulator's truth (optional: a broken one is left out)
        return dict(load_yaml(flight_dir / "truth.yaml"))
    except FglocError:
        return None


CSV_COLUMNS = ("estimator", "source", "runtime_s", "frames", "frames_with_landmarks", "ape_rmse_cm",
               "ape_rmse_with_landmarks_cm",
               "x_cm", "y_cm", "z_cm", "sd_x_cm", "sd_y_cm", "sd_z_cm", "roll_deg", "pitch_deg", "yaw_deg",
               "inside_3sigma_x", "inside_3sigma_y", "inside_3sigma_z", "nees_mean", "o_la_deg", "o_la_sigma_deg",
               "mean_sigma_x_cm", "mean_sigma_y_cm", "mean_sigma_z_cm", "flagged_landmarks", "rejected")


def _csv(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c, "")
            if isinstance(v, float):
                v = "" if not math.isfinite(v) else f"{v:.6g}"
            cells.append(v)
        w.writerow(cells)
    return buf.getvalue()


def build_report(flight_dir: str | Path, out_dir: str | Path | None = None, runs: int = 0,
                 models: Sequence[str] = MEASUREMENT_MODELS, smoother_modes: Sequence[str] = SMOOTHER_MODES,
                 ukf: bool = True, rerun: bool = False, config: EvaluationConfig | None = None,
                 sim_config: Any = None, ukf_config: str | Path | None = None,
                 smoother_config: str | Path | None = None, progress: bool = True,
                 echo: Callable[[str], None] = lambda s: None) -> ReportResult:
    """Write the report of the flight folder ``flight_dir`` into ``out_dir``
    (default ``FLIGHT/out/report/``); see the module docstring.

    ``sim_config``: the simulation YAML (or a ``SimConfig``) for ``runs`` > 0 (default: the bundled
    ``thesis_sim.yaml``, accepted only if re-simulating the seed in ``truth.yaml``
    reproduces this flight's frames and groundtruth).
    """
    from fgloc.evaluation import plots
    from fgloc.flight import read_flight
    cfg = config or EvaluationConfig()
    flight_dir = Path(flight_dir)
    out = Path(out_dir) if out_dir is not None else default_output(flight_dir, "report")
    # default output: runs land where `fgloc ukf` / `fgloc smooth` write (and are reused next time)
    estimators_dir = flight_dir / "out" if out_dir is None else out / "estimators"
    flight = read_flight(flight_dir)
    truth = _truth(flight_dir)
    names = estimator_names(models, smoother_modes, ukf)
    est_runs, skipped = collect_estimators(flight, flight_dir, names, estimators_dir, rerun, progress, ukf_config,
                                           smoother_config, echo)
    if not est_runs:
        raise FglocError(f"{flight_dir}: no estimator produced a trajectory: "
                         + "; ".join(f"{k}: {v}" for k, v in skipped.items()))
    est_runs, aliases = merge_duplicates(est_runs, ("ukf",) + default_smoother_names())
    analyses = {n: analyse(r, flight, cfg) for n, r in est_runs.items()}
    trajs = [r.trajectory for r in est_runs.values()]
    ukf_name = "ukf" if "ukf" in est_runs else None
    primary = next((n for n in default_smoother_names() if n in est_runs), None) or next(
        (n for n in est_runs if n.startswith("smoother-batch")), None) or next(
        (n for n in est_runs if n.startswith("smoother-")), None)
    first = [n for n in (ukf_name, primary) if n is not None]           # the first screen's pair leads every list
    est_runs = {n: est_runs[n] for n in first + [n for n in est_runs if n not in first]}
    analyses = {n: analyses[n] for n in est_runs}
    trajs = [r.trajectory for r in est_runs.values()]
    colours = plots.colour_map(list(est_runs), ukf_name, primary)
    cols = [colours[n] for n in est_runs]
    ref = _reference(flight)
    has_gt = ref is not None
    k = cfg.sigma_k
    figs: list[Figure] = []
    dpi = cfg.figure_dpi

    def add(file, title, caption, fig, first_screen=False):
        figs.append(Figure(file, title, caption, plots.figure_png_bytes(fig, dpi), first_screen))

    ref_xy = (ref[0], ref[1]) if has_gt else None
    # ---- first screen: the thesis UKF against the default smoother
    pair = [n for n in (ukf_name, primary) if n is not None]
    h2h = head_to_head(est_runs[ukf_name].trajectory, est_runs[primary].trajectory) if len(pair) == 2 else None
    if has_gt and pair and all(analyses[n].evaluation is not None for n in pair):
        add("compare.png", "Position error: " + " vs ".join(pair),
            f"Estimate minus groundtruth per L axis in millimetres with each estimator's ±{k:g} sigma (light fill of "
            "its colour); y axes fitted to the frames with landmarks in view; shaded: no landmark in view.",
            plots.plot_errors_compared([(n, colours[n], analyses[n].evaluation) for n in pair], k), True)
    elif h2h is not None:
        add("difference.png", f"{pair[0]} minus {pair[1]}",
            f"The difference of the two estimates per L axis in millimetres with each one's ±{k:g} sigma; y axes "
            "fitted to the frames with landmarks in view; shaded: no landmark in view.",
            plots.plot_difference(h2h["t"], h2h["diff_m"], h2h["sigma_ukf_m"], h2h["sigma_smoother_m"], h2h["seen"],
                                  (pair[0], pair[1]), k), True)
    if pair:
        add("xy_main.png", "XY trajectory: " + " vs ".join(pair),
            f"Horizontal positions in L, to scale, with {k:g}-sigma ellipses every {cfg.ellipse_every} frames"
            + ("; black dots: groundtruth." if has_gt else "."),
            plots.plot_xy([est_runs[n].trajectory for n in pair], ref_xy, flight.landmarks, cfg.ellipse_every, k,
                          colours=[colours[n] for n in pair]), True)
    # ---- every estimator
    add("xy.png", "XY trajectory (thesis Fig. 7.3)",
        f"Estimated horizontal positions in L, to scale, with {k:g}-sigma ellipses every {cfg.ellipse_every} frames; "
        "pink squares: the landmark boards of landmarks.yaml" + ("; black dots: groundtruth." if has_gt else "."),
        plots.plot_xy(trajs, ref_xy, flight.landmarks, cfg.ellipse_every, k, colours=cols))
    add("altitude.png", "Altitude (thesis Fig. 7.4)",
        f"Z in L over time with {k:g}-sigma bands" + ("; black dots: groundtruth." if has_gt else "."),
        plots.plot_altitude(trajs, ref_xy, k, colours=cols))
    for n, a in analyses.items():
        if a.evaluation is not None:
            add(f"errors_{n}.png", f"Position error, {n} (thesis Fig. 7.5 a-c)",
                f"Estimate minus groundtruth per L axis in millimetres; grey: ±{k:g} sigma of the estimator; y axes "
                "fitted to the frames with landmarks in view; shaded: no landmark in view.",
                plots.plot_axis_errors(a.evaluation, k, colour=colours[n], unit="mm", fit_to_landmarks=True))
    add("orientation.png", "Orientation (thesis Fig. 7.5 d)", "Z-Y-X Euler angles of R_L_B, degrees.",
        plots.plot_orientation(trajs, (ref[0], ref[2]) if has_gt and ref[2] is not None else None, colours=cols))
    cov_frame = None
    ukf_run = est_runs["ukf"].ukf_run if "ukf" in est_runs else None
    if "ukf" in est_runs and ukf_run is None:
        try:                                  # reused outputs lack the prior covariances: rerun the cheap UKF
            _, ukf_run = make_runner("ukf", ukf_config)(flight, False)
        except FglocError:
            ukf_run = None
    if ukf_run is not None:
        cov_frame = covariance_update_frame(ukf_run)
        if cov_frame is not None:
            kf = cov_frame
            add("covariance_update.png", "UKF covariance before and after a measurement update (thesis Fig. 7.6)",
                f"Frame {kf} (t = {ukf_run.trajectory.t[kf]:.2f} s, {ukf_run.trajectory.landmarks_in_view[kf]} landmarks): "
                f"blue, the predicted mean and {k:g}-sigma ellipse; red, after the landmark updates "
                "(the frame where the updates shrank the XY covariance most).",
                plots.plot_covariance_update(ukf_run.x_prior[kf, :3], ukf_run.P_prior[kf, :3, :3],
                                             ukf_run.x[kf, :3], ukf_run.P[kf, :3, :3], k))
    from fgloc.measurements import frame_times
    _, t_frames = frame_times(flight)
    det = flight.detections
    in_view = next(iter(est_runs.values())).trajectory.landmarks_in_view if len(t_frames) == len(trajs[0]) else None
    if det is not None:
        add("visibility.png", "Landmark visibility", "A tick for each frame a landmark was detected in; below, landmarks per frame.",
            plots.plot_visibility(t_frames, det.t, det.landmark_id, [lm.id for lm in flight.landmarks.landmarks], in_view))
    true_ola = float(truth["o_la"]) if truth and isinstance(truth.get("o_la"), (int, float)) else None
    add("o_la.png", "Landmark alignment angle O_LA",
        f"Estimate with ±{k:g}-sigma bars" + ("; dashed: the simulation's true value." if true_ola is not None else "."),
        plots.plot_o_la([n for n in est_runs], [r.trajectory.o_la for r in est_runs.values()],
                        [r.trajectory.o_la_sigma for r in est_runs.values()], true_ola, k))
    for n, a in analyses.items():
        if len(a.residuals.ids):
            add(f"residuals_{n}.png", f"Per-landmark residuals, {n}",
                f"Measured minus mapped landmark position in L per detection; normalised by the robust spread of all "
                f"detections; flagged above {cfg.residual_flag_sigma:g}.",
                plots.plot_residuals(a.residuals.ids, a.residuals.rms_normalised, a.residuals.rms_offset,
                                     cfg.residual_flag_sigma, a.residuals.flagged, title=f"{n}: per-landmark residuals"))
    if has_gt:
        series = [(n, a.evaluation.t, a.evaluation.nees) for n, a in analyses.items() if a.evaluation is not None]
        if series:
            band1 = metrics.chi2_interval(3, 1, cfg.nees_confidence)
            add("nees.png", "Position NEES", f"e^T P^-1 e per frame; green: {100 * cfg.nees_confidence:g}% chi-square(3) band.",
                plots.plot_nees(series, band1, 3))
    mc = None
    if runs and runs > 0:
        sim_cfg = _sim_config_for(flight, flight_dir, truth, sim_config)
        mc_run = monte_carlo(sim_cfg, runs, [n for n in names if n in est_runs] or names, cfg, ukf_config=ukf_config,
                         smoother_config=smoother_config, progress=progress)
        mc = mc_run.summary
        if mc_run.anees:
            add("monte_carlo_nees.png", f"Monte Carlo consistency ({runs} runs)",
                "Average position NEES over the runs per frame against the chi-square band of the average.",
                plots.plot_monte_carlo_nees(mc_run.t, mc_run.anees, tuple(mc["nees_band"]), 3, runs))

    # ---- the antenna measurement (spec section 6), when the flight has antenna.yaml
    antenna = None
    if (flight_dir / "antenna.yaml").is_file():
        antenna = antenna_section(flight_dir, out, progress, echo)
        for file, title, caption, fig in antenna.pop("figures", []):
            figs.append(Figure(file, title, caption, plots.figure_png_bytes(fig, dpi), False))

    # ---- write
    out.mkdir(parents=True, exist_ok=True)
    for f in figs:
        write_bytes(out / f.file, f.png)
    rows = [a.row for a in analyses.values()]
    write_text(out / "metrics.csv", _csv(rows, CSV_COLUMNS))
    metrics_json = {
        "flight": str(flight_dir), "groundtruth": has_gt, "config": dataclasses.asdict(cfg),
        "thesis_table_6_2": THESIS_TABLE_6_2, "thesis_table_7_1": THESIS_TABLE_7_1,
        "estimators": {n: {"row": a.row,
                           "evaluation": a.evaluation.summary if a.evaluation is not None else None,
                           "residuals": a.residuals.as_rows(), "flagged_landmarks": list(a.residuals.flagged),
                           "rejections": a.rejections, "info": a.run.trajectory.info}
                       for n, a in analyses.items()},
        "skipped": skipped, "covariance_update_frame": cov_frame, "truth": truth,
        "default_smoother": primary, "duplicates": aliases,
        "head_to_head": None if h2h is None else {k_: v for k_, v in h2h.items()
                                                  if k_ not in ("t", "diff_m", "seen", "sigma_ukf_m", "sigma_smoother_m")},
        "monte_carlo": mc, "figures": [f.file for f in figs], "antenna": antenna,
    }
    write_text(out / "metrics.json", json.dumps(json_safe(metrics_json), indent=2, default=str) + "\n")
    page = render_html(flight, flight_dir, analyses, skipped, figs, has_gt, mc, cfg, truth,
                       pair=pair, aliases=aliases, head=metrics_json["head_to_head"], antenna=antenna)
    html_path = write_text(out / "report.html", page)
    return ReportResult(out, html_path, figs, metrics_json, skipped)


def antenna_section(flight_dir: Path, out: Path, progress: bool = False,
                    echo: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """The antenna section: ``fgloc source`` on the flight (its samples.csv; the batch run
    reused or run), source.csv written into the report's folder; the verdict (share of the
    samples whose 2-sigma position is under 1 cm), the figures (``(file, title, caption,
    matplotlib figure)``) and a few rows; or ``{"error": ...}`` when it cannot be computed."""
    from fgloc.antenna.plots import plot_cuts, plot_theta_phi
    from fgloc.antenna.run import REQUIREMENT, REQUIREMENT_K, position_sigma, run_source

    try:
        done = run_source(flight_dir, out=out / "source.csv", progress=progress, echo=echo)
    except FglocError as exc:
        return {"error": f"no antenna section: {exc}"}
    s = done.summary()
    v, iv = done.poses.values, done.poses.in_view
    pos = position_sigma(v)
    verdict = (f"{100 * s['share_within_requirement']:.1f} % of the {s['samples']} samples have their source position "
               f"within {100 * REQUIREMENT:g} cm at {REQUIREMENT_K:g} sigma (3-D position sigma)")
    rows = [("samples", str(s["samples"])), ("between frames that saw landmarks", f"{100 * np.mean(iv):.1f} %"),
            ("median position sigma", f"{1000 * np.median(pos):.2f} mm"),
            ("median sigma theta / phi / psi", " / ".join(f"{1000 * _finite_median(v[c]):.2f}" for c in
                                                         ("sigma_theta", "sigma_phi", "sigma_psi")) + " mrad"),
            ("range r", f"{np.min(v['r']):.2f} to {np.max(v['r']):.2f} m"),
            ("solution", s["solution"])]
    figures = [("antenna_theta_phi.png", "Samples on the (theta, phi) plane",
                f"Each sample at theta cos(phi), theta sin(phi) (degrees), coloured by {REQUIREMENT_K:g} x its position "
                f"sigma over the {100 * REQUIREMENT:g} cm requirement (green under it); circled: dead-reckoned samples.",
                plot_theta_phi(v, iv, pos, REQUIREMENT, REQUIREMENT_K)),
               ("antenna_cuts.png", "theta and psi along the samples",
                "The cuts as theta against sample, with the polarisation angle psi.", plot_cuts(v, iv))]
    return {"verdict": verdict, "rows": rows, "summary": s, "figures": figures}


def _finite_median(a) -> float:
    a = np.asarray(a, float)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if len(a) else math.nan


def _sim_config_for(flight, flight_dir: Path, truth: dict | None, sim_config: Any):
    """The simulation config for Monte Carlo; the bundled one only if it reproduces this flight."""
    from fgloc.config import config_path
    from fgloc.sim import load_sim_config, simulate
    if sim_config is not None and not isinstance(sim_config, (str, Path)):
        return sim_config                                  # a SimConfig already
    if sim_config is not None:
        return load_sim_config(config_path(sim_config))
    if truth is None or "seed" not in truth:
        raise FglocError(f"{flight_dir}: --runs needs a simulated flight (truth.yaml with its seed) or --sim-config")
    cfg = load_sim_config(config_path("thesis_sim.yaml"))
    again = simulate(cfg, int(truth["seed"])).flight
    gt, gt2 = flight.groundtruth, again.groundtruth
    if gt is None or gt2 is None or len(gt.t) != len(gt2.t) or not np.allclose(gt.p_L, gt2.p_L, atol=1e-6):
        raise FglocError(f"{flight_dir}: the bundled thesis_sim.yaml does not reproduce this flight; "
                         "pass the simulation config with --sim-config")
    return cfg


def _plain(v: Any) -> str:
    """A value for a sentence: numbers to 4 significant digits, short lists joined, long
    lists and mappings as their size (never a Python repr)."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.4g}" if math.isfinite(float(v)) else "–"
    if isinstance(v, (list, tuple, np.ndarray)):
        v = list(v)
        if len(v) <= 6 and all(isinstance(x, (int, float, np.integer, np.floating, str)) for x in v):
            return ", ".join(_plain(x) for x in v) if v else "none"
        return f"{len(v)} items"
    if isinstance(v, dict):
        return f"{len(v)} entries"
    if v is None:
        return "none"
    text = str(v)
    return text if len(text) <= 120 else text[:117] + "..."


def _name_cell(name: str, aliases: dict[str, list[str]]) -> str:
    also = aliases.get(name)
    return name + (f" (= {', '.join(also)})" if also else "")


def _vec3(v: Any, scale: float, digits: int = 3) -> str:
    try:
        x = [float(c) * scale for c in v]
    except (TypeError, ValueError):
        return _esc(_plain(v))
    return "[" + ", ".join(f"{c:+.{digits}f}" for c in x) + "]"


def _deg(v):
    return None if not isinstance(v, (int, float)) else math.degrees(float(v))


def _num(v: Any, digits: int, sign: bool = False) -> str:
    """A number to ``digits`` significant digits (``+`` shown with ``sign``), or – ."""
    if not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(float(v)):
        return "–"
    return f"{float(v):{'+' if sign else ''}.{digits}g}"


def calibration_html(cal: dict[str, Any]) -> str:
    """The ``calibration`` mapping of a summary.json (spec section 5) as a table and, for
    ``landmark_offsets``, a per-id table; angles in degrees, times in milliseconds."""
    rows: list[list[str]] = []
    done = set()
    if "time_offset" in cal:
        sig = cal.get("time_offset_sigma")
        rows.append(["time offset (camera - telemetry)", f"{1e3 * float(cal['time_offset']):+.3f} ms"
                     + (f" ± {1e3 * float(sig):.3f} ms" if isinstance(sig, (int, float)) else "")])
        done |= {"time_offset", "time_offset_sigma"}
    if "camera_misalignment" in cal:
        sig = cal.get("camera_misalignment_sigma")
        rows.append(["camera misalignment (rotation vector)", _vec3(cal["camera_misalignment"], 180.0 / math.pi)
                     + " deg" + (f" ± {_vec3(sig, 180.0 / math.pi)} deg" if sig is not None else "")])
        done |= {"camera_misalignment", "camera_misalignment_sigma"}
    if "readout_time" in cal:
        sig = cal.get("readout_time_sigma")
        rows.append(["rolling-shutter readout time", f"{1e3 * float(cal['readout_time']):.3f} ms"
                     + (f" ± {1e3 * float(sig):.3f} ms" if isinstance(sig, (int, float)) else "")])
        done |= {"readout_time", "readout_time_sigma"}
    if "velocity_latency" in cal:
        sig = cal.get("velocity_latency_sigma")
        rows.append(["velocity latency", f"{1e3 * float(cal['velocity_latency']):+.2f} ms"
                     + (f" ± {1e3 * float(sig):.2f} ms" if isinstance(sig, (int, float)) else "")])
        done |= {"velocity_latency", "velocity_latency_sigma"}
    lens_keys = {"intrinsics", "intrinsics_sigma", "intrinsics_change", "intrinsics_prior_sigma"}
    yaw_keys = {"landmark_yaw_offsets", "landmark_yaw_offsets_sigma"}
    done |= lens_keys | yaw_keys | {"landmark_offsets_sigma"}
    for key, val in cal.items():
        if key not in done and key != "landmark_offsets":
            rows.append([key.replace("_", " "), _esc(_plain(val))])
    parts = [_table(None, rows)] if rows else []
    lens = cal.get("intrinsics")
    if isinstance(lens, dict) and lens:
        lrows = []
        for k, v in lens.items():
            cells = [_esc(k), _num(v, 6)]
            for src in ("intrinsics_sigma", "intrinsics_change", "intrinsics_prior_sigma"):
                other = cal.get(src) if isinstance(cal.get(src), dict) else {}
                cells.append(_num(other.get(k), 4, sign=src == "intrinsics_change"))
            lrows.append(cells)
        parts.append("<p>Lens: the refined intrinsics (pixels; distortion coefficients unitless), their "
                     "posterior 1σ, the change from camera.yaml and the prior's 1σ.</p>"
                     + _table(["intrinsic", "value", "1σ", "change", "prior 1σ"], lrows))
    yaws = cal.get("landmark_yaw_offsets")
    if isinstance(yaws, dict) and yaws:
        ysig = cal.get("landmark_yaw_offsets_sigma") if isinstance(cal.get("landmark_yaw_offsets_sigma"), dict) else {}
        yrows = [[_esc(str(lid)), _num(_deg(yaws[lid]), 4, sign=True), _num(_deg(ysig.get(lid)), 4)]
                 for lid in sorted(yaws, key=lambda x: int(x) if str(x).lstrip("-").isdigit() else str(x))]
        parts.append("<p>Landmark yaw offsets: estimated yaw minus landmarks.yaml's, degrees.</p>"
                     + _table(["landmark", "Δyaw [deg]", "1σ [deg]"], yrows))
    offs = cal.get("landmark_offsets")
    osig = cal.get("landmark_offsets_sigma") if isinstance(cal.get("landmark_offsets_sigma"), dict) else {}
    if isinstance(offs, dict) and offs:
        lrows = []
        for lid in sorted(offs, key=lambda x: int(x) if str(x).lstrip("-").isdigit() else str(x)):
            v = offs[lid]
            off, sig = (v.get("offset"), v.get("sigma")) if isinstance(v, dict) else (v, osig.get(lid))
            try:
                o = [1e3 * float(c) for c in off]
            except (TypeError, ValueError):
                continue
            cells = [str(lid)] + [f"{c:+.2f}" for c in o] + [f"{math.sqrt(sum(c * c for c in o)):.2f}"]
            cells.append(_vec3(sig, 1e3, 2) if sig is not None else "–")
            lrows.append(cells)
        parts.append("<p>Landmark offsets: estimated position minus landmarks.yaml's, millimetres.</p>"
                     + _table(["landmark", "ΔX [mm]", "ΔY [mm]", "ΔZ [mm]", "|Δ| [mm]", "1σ [mm]"], lrows))
    return "\n".join(parts)


def _figure_html(f: Figure) -> str:
    b64 = base64.b64encode(f.png).decode("ascii")
    return (f'<figure id="{_esc(f.file[:-4])}"><img src="data:image/png;base64,{b64}" alt="{_esc(f.title)}" '
            f'data-file="{_esc(f.file)}" /><figcaption><b>{_esc(f.title)}.</b> {_esc(f.caption)}</figcaption></figure>')


def render_html(flight, flight_dir: Path, analyses: dict[str, EstimatorAnalysis], skipped: dict[str, str],
                figs: Sequence[Figure], has_gt: bool, mc: dict | None, cfg: EvaluationConfig,
                truth: dict | None, pair: Sequence[str] = (), aliases: dict[str, list[str]] | None = None,
                head: dict[str, Any] | None = None, antenna: dict[str, Any] | None = None) -> str:
    """The self-contained report page (well-formed XHTML-compatible HTML5; every figure
    embedded, no script, no link to another file).

    First section: the thesis UKF against the default smoother (``pair``), their errors and
    sigmas over the frames with landmarks in view and how far apart they are (``head``, see
    :func:`head_to_head`); then calibration results and warnings; then every estimator
    (duplicates merged, ``aliases``), residuals and Monte Carlo."""
    aliases = aliases or {}
    name = flight.meta.name or flight_dir.name
    det = flight.detections
    parts = [f"<h1>fgloc report: {_esc(name)}</h1>"]

    # ---- first screen
    if pair:
        parts.append("<h2>" + _esc(" or ".join({"ukf": "Thesis UKF"}.get(n, n) for n in pair))
                     + (": how far apart, how sure" if len(pair) == 2 else "") + "</h2>")
        lines = []
        if head is not None:
            d, mx = head["mean_abs_diff_mm"], head["max_abs_diff_mm"]
            lines.append(f"Over the {head['frames']} frames with landmarks in view the two estimates differ by "
                         f"{d[0]:.2f} / {d[1]:.2f} / {d[2]:.2f} mm on average in X / Y / Z (at most "
                         f"{mx[0]:.2f} / {mx[1]:.2f} / {mx[2]:.2f} mm). Their own 1-sigma there: "
                         f"{pair[0]} {' / '.join(f'{v:.2f}' for v in head['ukf_sigma_mm'])} mm, "
                         f"{pair[1]} {' / '.join(f'{v:.2f}' for v in head['smoother_sigma_mm'])} mm.")
        for n in pair:
            info = analyses[n].run.trajectory.info or {}
            named = list(info.get("thesis_defects") or []) + (["velocity: frame"] if info.get("velocity") == "frame" else [])
            if named:
                lines.append(f"{_esc(n)} runs with thesis defects switched on: {_esc(', '.join(map(str, named)))}.")
        if has_gt:
            for n in pair:
                ev = analyses[n].evaluation
                if ev is not None:
                    lines.append(f"<b>{_esc(_name_cell(n, aliases))}</b>: {_esc(ev.headline)}.")
            for n in pair:
                r = analyses[n].row
                if "x_cm" in r:
                    lines.append(f"{_esc(_name_cell(n, aliases))} against groundtruth: mean |error| "
                                 f"{10 * r['x_cm']:.2f} / {10 * r['y_cm']:.2f} / {10 * r['z_cm']:.2f} mm, "
                                 f"{100 * r['inside_3sigma_x']:.0f} / {100 * r['inside_3sigma_y']:.0f} / "
                                 f"{100 * r['inside_3sigma_z']:.0f} % of the frames inside ±3 sigma.")
        else:
            lines.append("This flight has no groundtruth.csv: the two estimates are compared with each other only.")
        parts.append("<p>" + "<br />".join(lines) + "</p>")
        hdr = ["estimator", "mean |e| X [mm]", "Y [mm]", "Z [mm]", "mean σ X [mm]", "Y [mm]", "Z [mm]",
               "in ±3σ X/Y/Z", "yaw [deg]", "pitch [deg]", "roll [deg]"]
        rows, cls = [], []
        for n in pair:
            r = analyses[n].row
            rows.append([_name_cell(n, aliases)]
                        + [_fmt(10 * r[c], 2) if isinstance(r.get(c), float) else "–" for c in ("x_cm", "y_cm", "z_cm")]
                        + [_fmt(10 * r[f"mean_sigma_{ax}_cm"], 2) for ax in "xyz"]
                        + ["/".join(_fmt(r.get(f"inside_3sigma_{ax}"), 2) for ax in "xyz") if has_gt else "–"]
                        + [_fmt(r.get(c), 3) for c in ("yaw_deg", "pitch_deg", "roll_deg")])
            cls.append("")
        t62 = THESIS_TABLE_6_2
        rows.append(["thesis Table 6.2 (its simulation)"] + [_fmt(10 * t62[c], 1) for c in ("x_cm", "y_cm", "z_cm")]
                    + ["–"] * 4 + [_fmt(t62[c], 2) for c in ("yaw_deg", "pitch_deg", "roll_deg")])
        cls.append("thesis")
        parts.append(_table(hdr, rows, cls))
        parts.append("<p>Statistics over the frames with landmarks in view (the thesis's rule); mean σ: the "
                     "estimator's own 1-sigma there; in ±3σ: share of those frames whose error is inside ±3 sigma "
                     "(0.997 if the sigma is honest).</p>")
        parts.extend(_figure_html(f) for f in figs if f.first_screen)

    # ---- calibration and warnings
    cal_names = [n for n in ([*pair] + [n for n in analyses if n not in pair])
                 if isinstance((analyses[n].run.trajectory.info or {}).get("calibration"), dict)]
    parts.append("<h2>Calibration</h2>")
    if cal_names:
        for n in cal_names:
            parts.append(f"<h3>{_esc(_name_cell(n, aliases))}</h3>")
            parts.append(calibration_html(analyses[n].run.trajectory.info["calibration"]))
    else:
        parts.append("<p>No estimator reported calibration results (summary.json has no <code>calibration</code>).</p>")
    warn = [(n, w) for n, a in analyses.items() for w in ((a.run.trajectory.info or {}).get("warnings") or [])]
    if warn:
        parts.append("<h2>Warnings</h2><ul>" + "".join(f'<li class="skip"><b>{_esc(n)}</b>: {_esc(str(w))}</li>'
                                                        for n, w in warn) + "</ul>")

    # ---- the flight
    parts.append("<h2>Flight</h2>")
    info_rows = [
        ["flight folder", _esc(flight_dir)],
        ["notes", _esc(flight.meta.notes or "–")],
        ["camera frames", _fmt(len(flight.frames.t) if flight.frames is not None else len(set(det.frame.tolist())) if det is not None else 0)],
        ["detections", _fmt(len(det.frame) if det is not None else 0)],
        ["landmarks in landmarks.yaml", _fmt(len(flight.landmarks.landmarks))],
        ["telemetry", f"{_esc(Path(flight.telemetry.source).name)}, {len(flight.telemetry.t)} samples"],
        ["groundtruth", "yes (groundtruth.csv)" if has_gt else "no"],
    ]
    parts.append(_table(None, info_rows))
    if not has_gt:
        parts.append('<p class="note">This flight has no <code>groundtruth.csv</code>: the report shows the '
                     "estimates, their covariances, the measurement residuals and what was rejected only; "
                     "no error, NEES or accuracy figure can be computed.</p>")

    # ---- every estimator
    parts.append("<h2>All estimators</h2>")
    rows = []
    for n, a in analyses.items():
        tr = a.run.trajectory
        rows.append([_name_cell(n, aliases), _esc(a.run.source), _fmt(a.run.seconds, 2), _fmt(len(tr)),
                     _fmt(int(np.sum(tr.with_landmarks))),
                     f"{math.degrees(tr.o_la):.3f} ± {math.degrees(tr.o_la_sigma):.3f}" if math.isfinite(tr.o_la) else "–",
                     _esc(" ".join(map(str, a.residuals.flagged)) or "none")])
    parts.append(_table(["estimator", "source", "run time [s]", "frames", "with landmarks", "O_LA ± 1σ [deg]",
                         "flagged landmarks"], rows))
    if truth and isinstance(truth.get("o_la"), (int, float)):
        parts.append(f"<p>Simulation truth: O_LA = {math.degrees(float(truth['o_la'])):.3f} deg (truth.yaml).</p>")
    if skipped:
        parts.append("<p>Skipped:</p><ul>" + "".join(f'<li class="skip"><b>{_esc(k_)}</b>: {_esc(str(v))}</li>'
                                                       for k_, v in skipped.items()) + "</ul>")
    if has_gt:
        parts.append("<h3>Accuracy: every estimator against the thesis (Tables 6.2 and 7.1)</h3>")
        hdr = ["estimator", "X [cm]", "Y [cm]", "Z [cm]", "SD X [cm]", "SD Y [cm]", "SD Z [cm]", "yaw [deg]",
               "pitch [deg]", "roll [deg]", "3-D RMSE, landmarks in view [mm]", "3-D RMSE, all frames [mm]",
               "in 3σ X/Y/Z", "NEES"]
        rows, cls = [], []
        for tname, t in (("thesis Table 6.2 (simulation)", THESIS_TABLE_6_2), ("thesis Table 7.1 (flight tests)", THESIS_TABLE_7_1)):
            rows.append([tname] + [_fmt(t.get(c), 2) for c in ("x_cm", "y_cm", "z_cm", "sd_x_cm", "sd_y_cm", "sd_z_cm")]
                        + [_fmt(t.get(c), 3) for c in ("yaw_deg", "pitch_deg", "roll_deg")] + ["–", "–", "–", "–"])
            cls.append("thesis")
        for n, a in analyses.items():
            r = a.row
            if a.evaluation is None:
                continue
            rows.append([_name_cell(n, aliases)] + [_fmt(r.get(c), 3) for c in ("x_cm", "y_cm", "z_cm", "sd_x_cm", "sd_y_cm", "sd_z_cm")]
                        + [_fmt(r.get(c), 3) for c in ("yaw_deg", "pitch_deg", "roll_deg")]
                        + [_fmt(10 * r["ape_rmse_with_landmarks_cm"], 2), _fmt(10 * r["ape_rmse_cm"], 2),
                           "/".join(_fmt(r.get(f"inside_3sigma_{ax}"), 2) for ax in "xyz"), _fmt(r.get("nees_mean"), 2)])
            cls.append("")
        parts.append(_table(hdr, rows, cls))
        parts.append("<p>X/Y/Z: mean absolute error per L axis over the frames with landmarks in view (the thesis's "
                     "rule, Table 6.2); SD: mean 1-sigma over those frames; yaw/pitch/roll: mean absolute Z-Y-X Euler "
                     "error of R_L_B; 3-D RMSE over the frames with landmarks in view (the headline every command "
                     "prints), and beside it over all frames (the climb and landing included); in 3σ: "
                     "share of those frames whose error is inside ±3 sigma (0.997 for a consistent Gaussian); NEES: "
                     "mean position NEES (3 for a consistent estimator).</p>")
    parts.append("<h3>Figures</h3>")
    parts.extend(_figure_html(f) for f in figs if not f.first_screen and not f.file.startswith("antenna_"))
    if antenna is not None:
        parts.append("<h2>Antenna measurement</h2>")
        if antenna.get("error"):
            parts.append(f'<p class="skip">{_esc(antenna["error"])}</p>')
        else:
            parts.append(f'<p><b>{_esc(antenna["verdict"])}</b></p>')
            parts.append(_table(None, [[_esc(k), _esc(v)] for k, v in antenna["rows"]]))
            parts.extend(_figure_html(f) for f in figs if f.file.startswith("antenna_"))
    # residuals and rejections
    parts.append("<h3>Per-landmark residuals, down-weighting and rejection</h3>")
    for n, a in analyses.items():
        rr = a.residuals.as_rows()
        parts.append(f"<h4>{_esc(_name_cell(n, aliases))}</h4>")
        if not rr:
            parts.append("<p>No detection matches a frame of this trajectory.</p>")
        else:
            nis = {p["landmark_id"]: p for p in a.rejections.get("ukf_updates", [])}
            hdr = ["landmark", "detections", "mean offset X [cm]", "Y [cm]", "Z [cm]", "RMS offset [cm]", "RMS normalised"]
            if nis:
                hdr += ["mean NIS", "rejected"]
            rows, cls = [], []
            for r in rr:
                row = [str(r["landmark_id"]), _fmt(r["detections"]), _fmt(r["mean_offset_x_cm"]), _fmt(r["mean_offset_y_cm"]),
                       _fmt(r["mean_offset_z_cm"]), _fmt(r["rms_offset_cm"]), _fmt(r["rms_normalised"])]
                if nis:
                    p = nis.get(r["landmark_id"], {})
                    row += [_fmt(p.get("mean_nis")), _fmt(p.get("rejected"))]
                rows.append(row)
                cls.append("flag" if r["flagged"] else "")
            parts.append(_table(hdr, rows, cls))
            flagged = a.residuals.flagged
            parts.append(f"<p>Flagged (RMS normalised offset above {cfg.residual_flag_sigma:g}): "
                         f"{_esc(', '.join(map(str, flagged)) or 'none')}. Robust spread of all offsets: "
                         + ", ".join(f"{ax} {100 * s_:.2f} cm" for ax, s_ in zip("XYZ", a.residuals.scale_L)) + ".</p>")
        other = {k_: v for k_, v in a.rejections.items() if k_ not in ("ukf_updates",)}
        if other:
            parts.append("<p>Down-weighted / rejected: "
                         + _esc("; ".join(f"{k_.replace('_', ' ')} {_plain(v)}" for k_, v in other.items())) + ".</p>")
        elif "ukf_updates" not in a.rejections:
            parts.append("<p>The estimator reported no down-weighting or rejection figures.</p>")
    # Monte Carlo
    if mc is not None:
        parts.append(f"<h2>Monte Carlo over {mc['runs']} simulated flights (seeds {mc['seeds'][0]}–{mc['seeds'][1]})</h2>")
        hdr = ["estimator", "runs"] + list(MC_METRICS) + ["ANEES", "frames in band"]
        rows = []
        for n, e in mc["estimators"].items():
            rows.append([n, _fmt(e["runs_completed"])]
                        + [f"{_fmt(e['metrics'][k_]['mean'])} ± {_fmt(e['metrics'][k_]['sd'])}" for k_ in MC_METRICS]
                        + [_fmt(e.get("anees_mean")), _fmt(e.get("share_frames_in_band"))])
        parts.append(_table(hdr, rows))
        b = mc["nees_band"]
        parts.append(f"<p>mean ± sd over runs; ANEES: average position NEES over runs and frames; its "
                     f"{100 * mc['confidence']:g}% band for {mc['runs']} runs is [{b[0]:.2f}, {b[1]:.2f}].</p>")
        if mc["skipped"]:
            parts.append("<ul>" + "".join(f'<li class="skip">{_esc(k_)}: {_esc(str(v))}</li>' for k_, v in mc["skipped"].items()) + "</ul>")
    body = "\n".join(parts)
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\" />"
            f"<title>fgloc report: {_esc(name)}</title><style>{CSS}</style></head>\n<body>\n{body}\n"
            "<p><small>Written by fgloc report.</small></p></body></html>\n")
