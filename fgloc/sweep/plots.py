"""Sweep and planning figures (matplotlib, Agg): metric against parameter with 95 % error
bars, one line per estimator (and per value of any other swept parameter); the planner's
coverage map."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> Path:
    from fgloc.atomic import atomic_path
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=120, bbox_inches="tight")
    _plt().close(fig)
    return path


#: Ten colours (matplotlib's tab10), then each again with the next line style and marker:
#: every line of a plot tells apart from the others up to 40 lines.
_LINE_STYLES = ("-", "--", ":", "-.")
_MARKERS = ("o", "s", "^", "D")


def line_style(i: int) -> dict:
    """Colour, line style and marker of the ``i``-th line (distinct for i < 40)."""
    k = (i // 10) % len(_LINE_STYLES)
    return {"color": f"C{i % 10}", "linestyle": _LINE_STYLES[k], "marker": _MARKERS[k]}


def plot_metric(cells, x: str, metric: str, path: str | Path, thresholds: Sequence[float] = ()) -> Path | None:
    """``metric`` (mean over seeds, 95 % CI error bars) against swept parameter ``x``; one
    line per estimator and combination of the other swept values.  None when no cell has
    ``x``."""
    from fgloc.sweep.aggregate import series
    from fgloc.sweep.job import METRIC_INFO
    from fgloc.sweep.spec import parameter

    curves = series(cells, x, metric)
    if not curves:
        return None
    plt = _plt()
    prm = parameter(x)
    label, unit, scale = METRIC_INFO.get(metric, (metric, "", 1.0))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    xs_all = [v for xs, _, _ in curves.values() for v in xs]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs_all)
    cats = sorted({str(v) for v in xs_all}) if not numeric else None
    positive = []
    for j, (gid, (xs, mean, ci)) in enumerate(curves.items()):
        xv = (np.array(xs, float) * prm.display_scale) if numeric else np.array([cats.index(str(v)) for v in xs], float)
        name = gid[0] + "".join(f", {k}={parameter(k).display(v)}" for k, v in gid[1:] if v is not None)
        ok = np.isfinite(mean)
        if not ok.any():
            continue
        ax.errorbar(xv[ok], mean[ok] * scale, yerr=np.nan_to_num(ci[ok]) * scale, ms=4, capsize=3, label=name,
                    **line_style(j))
        positive.extend((mean[ok] * scale)[mean[ok] > 0])
    for i, th in enumerate(sorted(set(thresholds))):
        ax.axhline(th * scale, color="k", ls=("--", ":", "-.")[i % 3], lw=1, label=f"threshold {th * scale:g} {unit}")
    if positive and max(positive) / max(min(positive), 1e-300) > 30:
        ax.set_yscale("log")
    if not numeric:
        ax.set_xticks(range(len(cats)), cats)
    ax.set_xlabel(f"{prm.label or x}" + (f" [{prm.display_unit}]" if numeric and prm.display_unit else ""))
    ax.set_ylabel(f"{label}" + (f" [{unit}]" if unit else ""))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    with_ci = any(np.isfinite(ci).any() for _, _, ci in curves.values())
    ax.set_title(f"{label} vs {prm.label or x} " + ("(mean, 95 % CI over seeds)" if with_ci else "(one seed)"),
                 fontsize=9)
    return _save(fig, Path(path))


def plot_coverage(coverage, path: str | Path, min_visible: int = 3) -> Path:
    """The planner's coverage map (:class:`fgloc.plan.Coverage`): the number of landmarks
    fully in view from each point at the planned altitude and heading, the contour where it
    reaches ``min_visible``, the sheets, and the path (coloured by its count) if any."""
    from matplotlib.colors import BoundaryNorm
    from fgloc.sim.layouts import sheet_outline_L

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    counts = coverage.counts
    top = max(int(counts.max()), min_visible) + 1
    cmap = plt.get_cmap("viridis", top)
    norm = BoundaryNorm(np.arange(-0.5, top + 0.5), cmap.N)
    extent = (coverage.x[0], coverage.x[-1], coverage.y[0], coverage.y[-1])
    im = ax.imshow(counts, origin="lower", extent=extent, cmap=cmap, norm=norm, interpolation="nearest", aspect="equal")
    if (counts >= min_visible).any() and (counts < min_visible).any():
        ax.contour(coverage.x, coverage.y, (counts >= min_visible).astype(float), levels=[0.5], colors="w",
                   linewidths=1.2)
    for lm in coverage.landmarks.landmarks:
        s = sheet_outline_L(coverage.landmarks, lm.id)
        ax.fill(s[:, 0], s[:, 1], fc="none", ec="r", lw=0.8)
        ax.annotate(str(lm.id), lm.position[:2], color="r", fontsize=7)
    if coverage.path is not None:
        p = coverage.path
        ax.plot(p.p_L[:, 0], p.p_L[:, 1], "-", color="0.8", lw=0.8)
        ax.scatter(p.p_L[:, 0], p.p_L[:, 1], c=p.counts, cmap=cmap, norm=norm, s=8, edgecolors="k", linewidths=0.2)
    fig.colorbar(im, ax=ax, label="landmarks fully in view", ticks=range(top))
    ax.set_xlabel("X_L [m]")
    ax.set_ylabel("Y_L [m]")
    ax.set_title(f"coverage at {coverage.altitude:g} m, heading {np.degrees(coverage.yaw):.0f} deg from X_L "
                 f"(white: >= {min_visible} in view)", fontsize=9)
    return _save(fig, Path(path))
