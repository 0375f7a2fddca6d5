"""A finished sweep's report: ``table.csv`` (per-cell statistics), ``results.csv`` (every row
flat), ``plots/*.png`` and ``summary.md`` with the headline answers computed from the data
(interpolated between tested values, never hard-coded) and ``headlines.json``."""
from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path
from typing import Any, Sequence

from fgloc.atomic import write_text
from fgloc.sweep.aggregate import CellStats, aggregate, crossing, series
from fgloc.sweep.job import METRIC_INFO, METRICS, TIMING_COLUMNS
from fgloc.sweep.spec import SweepPlan, parameter

TABLE_METRICS = ("rmse_3d", "mae_x", "mae_y", "mae_z", "orientation_deg_mean", "nees_mean", "runtime_s")


def _num(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return str(v)


def table_csv(cells: Sequence[CellStats], swept: Sequence[str]) -> str:
    """Per-cell statistics as CSV: estimator, swept values, n, n_ok, then
    ``<metric>_mean, _std, _ci95, _median`` for every metric (SI units)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    metrics = list(METRICS) + ["runtime_s"]
    w.writerow(["estimator", *swept, "n", "n_ok"] + [f"{m}_{s}" for m in metrics for s in ("mean", "std", "ci95", "median")])
    for c in cells:
        w.writerow([c.estimator, *[_num(c.params.get(n)) for n in swept], c.n, c.n_ok]
                   + [_num(getattr(c, s)[m]) for m in metrics for s in ("mean", "std", "ci95", "median")])
    return buf.getvalue()


def results_csv(rows: Sequence[dict], swept: Sequence[str]) -> str:
    """Every row flat: key, estimator, swept values, replicate, seed, status, error, metrics,
    runtimes."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = list(METRICS) + list(TIMING_COLUMNS)
    w.writerow(["key", "estimator", *swept, "replicate", "seed", "status", "error", *cols])
    for r in rows:
        w.writerow([r["key"], r["estimator"], *[_num(r["params"].get(n)) for n in swept], r["replicate"], r["seed"],
                    r["status"], r.get("error") or "", *[_num(r.get(c)) for c in cols]])
    return buf.getvalue()


def _fmt_metric(metric: str, v: float) -> str:
    label, unit, scale = METRIC_INFO.get(metric, (metric, "", 1.0))
    if v is None or not math.isfinite(v):
        return "n/a"
    return f"{v * scale:.3g} {unit}".strip()


def headline_answers(plan: SweepPlan, cells: Sequence[CellStats]) -> list[dict[str, Any]]:
    """Every configured headline evaluated on every matching curve: a list of dicts with the
    estimator, the other swept values, the crossing and the formatted sentence."""
    answers = []
    for h in plan.config.headlines:
        prm = parameter(h.parameter)
        sel = [c for c in cells if all(_match(c.params.get(k), v) for k, v in h.where.items())]
        for gid, (xs, mean, ci) in series(sel, h.parameter, h.metric, failed_as_inf=True).items():
            other = {k: v for k, v in gid[1:] if k not in h.where and v is not None}
            cr = crossing([float(x) for x in xs], mean, ci, h.threshold, h.goal)
            cons = prm.display(cr.conservative) if cr.conservative is not None else "n/a"
            fields = {"estimator": gid[0], "threshold": _fmt_metric(h.metric, h.threshold),
                      "value": prm.display(cr.value) if cr.value is not None else "n/a",
                      "conservative": cons, "metric": METRIC_INFO.get(h.metric, (h.metric,))[0],
                      "parameter": prm.label or h.parameter, "goal_word": "at most" if h.goal == "max" else "at least",
                      "cell": ", ".join(f"{k} = {parameter(k).display(v)}" for k, v in other.items()) or "base values"}
            tested = f"{prm.display(xs[0])} to {prm.display(xs[-1])}"
            if cr.status == "crossed":
                try:
                    sentence = h.text.format(**fields)
                except (KeyError, IndexError, ValueError) as exc:
                    from fgloc.errors import ConfigError
                    raise ConfigError(f"sweep.headlines: cannot format text {h.text!r} ({exc}); "
                                      f"available fields: {', '.join(fields)}") from None
            elif cr.status == "all_below":
                sentence = (f"{fields['estimator']} ({fields['cell']}): {fields['metric']} stays under "
                            f"{fields['threshold']} at every tested {fields['parameter']} ({tested})")
            else:
                why = "not met at any" if not any(math.isinf(m) for m in mean) else "not met (or runs failed) at any"
                sentence = (f"{fields['estimator']} ({fields['cell']}): {fields['metric']} under {fields['threshold']} "
                            f"is {why} tested {fields['parameter']} ({tested})")
            answers.append({"metric": h.metric, "threshold": h.threshold, "parameter": h.parameter, "goal": h.goal,
                            "estimator": gid[0], "where": dict(h.where), "other": other, "status": cr.status,
                            "value": cr.value, "conservative": cr.conservative, "tested": list(cr.tested),
                            "means": [None if not math.isfinite(m) else float(m) for m in mean],
                            "failed_cells": [float(x) for x, m in zip(xs, mean) if math.isinf(m)],
                            "sentence": sentence})
    return answers


def _match(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def summary_markdown(plan: SweepPlan, rows: Sequence[dict], cells: Sequence[CellStats],
                     answers: Sequence[dict], plots: Sequence[Path]) -> str:
    cfg = plan.config
    n_fail = sum(r["status"] != "ok" for r in rows)
    lines = [f"# Sweep `{cfg.name}`", "",
             f"{len(rows)} runs: {len(cells)} cells ({', '.join(cfg.estimators)}) x {cfg.seeds} seeds"
             f"{'' if not n_fail else f'; {n_fail} runs failed (see results.csv)'}. "
             f"Swept: {', '.join(parameter(n).label or n for n in plan.swept) or 'nothing'}; "
             f"fixed: {', '.join(f'{k} = {parameter(k).display(v)}' for k, v in cfg.fixed.items()) or 'none'}. "
             f"Position errors over the frames with landmarks in view (the thesis's rule); "
             + ("mean over seeds ± 95 % confidence half-width." if cfg.seeds > 1 else
                "one seed: its value, no confidence interval (sweep more seeds for one)."), ""]
    if answers:
        lines += ["## Headline answers", ""]
        for a in answers:
            cons = (f" (conservative, upper 95 % bound: {parameter(a['parameter']).display(a['conservative'])})"
                    if a["status"] == "crossed" and a["conservative"] is not None else "")
            lines.append(f"- {a['sentence']}{cons}.")
        lines += ["", "Interpolated linearly between the two tested values around the threshold.", ""]
    lines += ["## Results", ""]
    head = ["estimator", *[parameter(n).label or n for n in plan.swept], "n ok"] + \
           [f"{METRIC_INFO[m][0]} [{METRIC_INFO[m][1]}]" if METRIC_INFO[m][1] else METRIC_INFO[m][0] for m in TABLE_METRICS]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for c in cells:
        vals = []
        for m in TABLE_METRICS:
            _, _, scale = METRIC_INFO[m]
            mu, ci = c.mean[m], c.ci95[m]
            if not math.isfinite(mu):
                vals.append("n/a")
            else:
                vals.append(f"{mu * scale:.3g}" + (f" ± {ci * scale:.2g}" if math.isfinite(ci) else ""))
        lines.append("| " + " | ".join([c.estimator, *[parameter(n).display(c.params.get(n)) if c.params.get(n) is not None
                                                         else "–" for n in plan.swept],
                                         f"{c.n_ok}/{c.n}", *vals]) + " |")
    if plots:
        lines += ["", "## Plots", ""] + [f"![{p.stem}](plots/{p.name})" for p in plots]
    return "\n".join(lines) + "\n"


def write_report(plan: SweepPlan, rows: Sequence[dict], out_dir: str | Path) -> dict[str, Any]:
    """Write table.csv, results.csv, plots/, headlines.json and summary.md into ``out_dir``;
    returns {name: path} plus ``headlines`` (the answers)."""
    from fgloc.sweep.plots import plot_metric

    out_dir = Path(out_dir)
    cells = aggregate(rows, plan.swept)
    answers = headline_answers(plan, cells)
    thresholds: dict[str, list[float]] = {}
    for h in plan.config.headlines:
        thresholds.setdefault(h.metric, []).append(h.threshold)
    plots = []
    for x in plan.swept:
        for m in plan.config.plot_metrics:
            p = plot_metric(cells, x, m, out_dir / "plots" / f"{m}_vs_{re.sub(r'[^A-Za-z0-9_-]', '_', x)}.png", thresholds.get(m, ()))
            if p is not None:
                plots.append(p)
    out = {
        "table": write_text(out_dir / "table.csv", table_csv(cells, plan.swept)),
        "results_csv": write_text(out_dir / "results.csv", results_csv(rows, plan.swept)),
        "headlines_json": write_text(out_dir / "headlines.json", json.dumps(answers, indent=2) + "\n"),
        "summary": write_text(out_dir / "summary.md", summary_markdown(plan, rows, cells, answers, plots)),
        "plots": plots,
        "headlines": answers,
    }
    return out
