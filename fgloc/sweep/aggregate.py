"""Aggregate the rows of a sweep: per cell (estimator + swept values) the mean, standard
deviation, 95 % confidence half-width of the mean and median of every metric over seeds; and
the headline answers (where a metric curve crosses a threshold).  Only numpy here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from fgloc.sweep.job import METRICS

#: Two-sided 95 % Student-t quantiles t_{0.975, dof}, dof = 1..30 (statistical tables).
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
         2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048,
         2.045, 2.042)


def t_quantile_975(dof: int) -> float:
    """t_{0.975} with ``dof`` degrees of freedom (table to 30, then the Cornish-Fisher
    expansion z + (z^3 + z) / (4 dof), accurate to 1e-3 there)."""
    if dof < 1:
        return float("nan")
    if dof <= len(_T975):
        return _T975[dof - 1]
    z = 1.959964
    return z + (z ** 3 + z) / (4.0 * dof)


@dataclass(frozen=True)
class CellStats:
    """One cell: ``estimator``, the swept ``params`` (name -> value), ``n`` rows, ``n_ok``
    rows that succeeded, and per metric ``mean, std, ci95`` (half-width of the 95 % interval
    of the mean), ``median`` over the successful rows (NaN when none)."""

    estimator: str
    params: dict[str, Any]
    n: int
    n_ok: int
    mean: dict[str, float] = field(default_factory=dict)
    std: dict[str, float] = field(default_factory=dict)
    ci95: dict[str, float] = field(default_factory=dict)
    median: dict[str, float] = field(default_factory=dict)


def _cell_id(row: dict, swept: Sequence[str]) -> tuple:
    return (row["estimator"],) + tuple(_hashable(row["params"].get(n)) for n in swept)


def _hashable(v):
    return tuple(v) if isinstance(v, list) else v


def aggregate(rows: Sequence[dict], swept: Sequence[str], metrics: Sequence[str] = METRICS + ("runtime_s",)) -> list[CellStats]:
    """Per-cell statistics of ``rows`` (results rows), cells in first-seen order."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(_cell_id(r, swept), []).append(r)
    out = []
    for cid, rs in groups.items():
        ok = [r for r in rs if r.get("status") == "ok"]
        st = CellStats(estimator=cid[0], params={n: rs[0]["params"].get(n) for n in swept}, n=len(rs), n_ok=len(ok))
        for m in metrics:
            v = np.array([r.get(m) for r in ok if r.get(m) is not None], float)
            v = v[np.isfinite(v)]
            if len(v) == 0:
                st.mean[m] = st.std[m] = st.ci95[m] = st.median[m] = float("nan")
                continue
            st.mean[m] = float(v.mean())
            st.median[m] = float(np.median(v))
            st.std[m] = float(v.std(ddof=1)) if len(v) > 1 else float("nan")
            st.ci95[m] = (t_quantile_975(len(v) - 1) * st.std[m] / math.sqrt(len(v))) if len(v) > 1 else float("nan")
        out.append(st)
    return out


def _sort_key(v):
    if v is None:
        return (2, 0.0, "")
    if isinstance(v, bool):
        return (0, float(v), "")
    if isinstance(v, (int, float)):
        return (0, float(v), "")
    return (1, 0.0, str(v))


def series(cells: Sequence[CellStats], x: str, metric: str,
           failed_as_inf: bool = False) -> dict[tuple, tuple[list, np.ndarray, np.ndarray]]:
    """Curves of ``metric`` against parameter ``x``: {(estimator, other swept values...):
    (x values sorted, means, ci95)}.  Cells where ``x`` does not apply (None) are left out.
    With ``failed_as_inf`` a cell where any run failed (e.g. never three landmarks in view)
    has mean +inf: it does not meet any threshold."""
    groups: dict[tuple, list[CellStats]] = {}
    for c in cells:
        if c.params.get(x) is None:
            continue
        other = tuple((k, _hashable(v)) for k, v in c.params.items() if k != x)
        groups.setdefault((c.estimator,) + other, []).append(c)
    out = {}
    for gid, cs in groups.items():
        cs = sorted(cs, key=lambda c: _sort_key(c.params[x]))
        means = [np.inf if (failed_as_inf and c.n_ok < c.n) else c.mean.get(metric, np.nan) for c in cs]
        out[gid] = ([c.params[x] for c in cs], np.array(means, float),
                    np.array([c.ci95.get(metric, np.nan) for c in cs], float))
    return out


@dataclass(frozen=True)
class Crossing:
    """A headline answer for one curve: ``value`` of the parameter where the mean metric
    reaches the threshold (None: ``status`` says why), ``conservative`` the same for the
    upper 95 % bound of the mean (mean + ci95), and ``status``: ``crossed`` (interpolated
    between two tested values), ``all_below`` (every tested value meets the threshold: the
    answer is at least the last tested value), ``none_below`` (no tested value does)."""

    value: float | None
    conservative: float | None
    status: str
    tested: tuple[float, ...]


def _crossing_one(x: np.ndarray, y: np.ndarray, threshold: float, goal: str) -> tuple[float | None, str]:
    ok = ~np.isnan(y)                   # +inf (failed runs) stays: it does not meet the threshold
    x, y = x[ok], y[ok]
    if len(x) == 0:
        return None, "none_below"
    if goal == "min":                   # walk from the largest value down
        x, y = x[::-1], y[::-1]
    if not y[0] < threshold:
        return None, "none_below"
    for i in range(1, len(x)):
        if not y[i] < threshold:        # first failure: interpolate between i-1 (below) and i
            if not np.isfinite(y[i]):   # the next value failed outright: no interpolation
                return float(x[i - 1]), "crossed"
            f = (threshold - y[i - 1]) / (y[i] - y[i - 1])
            return float(x[i - 1] + f * (x[i] - x[i - 1])), "crossed"
    return float(x[-1]), "all_below"


def crossing(x: Sequence[float], mean: np.ndarray, ci95: np.ndarray, threshold: float, goal: str = "max") -> Crossing:
    """Where a curve (``x`` ascending, ``mean`` metric, ``ci95`` half-widths) stops meeting
    ``mean < threshold``.

    ``goal="max"`` (e.g. placement error, spacing): starting from the smallest tested value,
    the largest value that still meets it, linearly interpolated up to the first tested
    value that fails.  ``goal="min"`` (e.g. resolution): the same from the largest value
    downwards, giving the smallest value that meets it.
    """
    if goal not in ("max", "min"):
        raise ValueError(f"crossing: goal must be 'max' or 'min', got {goal!r}")
    x = np.asarray(x, float)
    mean = np.asarray(mean, float)
    with np.errstate(invalid="ignore"):
        upper = mean + np.nan_to_num(np.asarray(ci95, float), nan=0.0)
    value, status = _crossing_one(x, mean, threshold, goal)
    # no interval (one seed): no conservative bound either, rather than the mean under its name
    cons = _crossing_one(x, upper, threshold, goal)[0] if np.isfinite(np.asarray(ci95, float)).any() else None
    return Crossing(value=value, conservative=cons, status=status, tested=tuple(float(v) for v in x))
