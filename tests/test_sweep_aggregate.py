"""Aggregation and headline crossings against hand-computed values."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fgloc.sweep.aggregate import aggregate, crossing, series, t_quantile_975


def test_t_quantiles():
    assert t_quantile_975(1) == pytest.approx(12.706)
    assert t_quantile_975(9) == pytest.approx(2.262)
    assert t_quantile_975(60) == pytest.approx(2.000, abs=2e-3)    # table value 2.000
    assert t_quantile_975(120) == pytest.approx(1.980, abs=1e-3)   # table value 1.980


def _row(est, x, v, status="ok"):
    return {"estimator": est, "params": {"placement_sigma": x}, "status": status, "rmse_3d": v}


def test_cell_statistics_match_numpy():
    vals = [0.01, 0.013, 0.007, 0.02]
    rows = [_row("ukf", 0.001, v) for v in vals] + [_row("ukf", 0.001, None, "failed")]
    (c,) = aggregate(rows, ["placement_sigma"], metrics=("rmse_3d",))
    assert (c.n, c.n_ok) == (5, 4)
    assert c.mean["rmse_3d"] == pytest.approx(np.mean(vals))
    assert c.std["rmse_3d"] == pytest.approx(np.std(vals, ddof=1))
    assert c.ci95["rmse_3d"] == pytest.approx(3.182 * np.std(vals, ddof=1) / 2)
    assert c.median["rmse_3d"] == pytest.approx(np.median(vals))


def test_crossing_interpolates_linearly():
    # mean 0.5 cm at 1 mm, 1.5 cm at 3 mm -> 1 cm reached at 2 mm
    cr = crossing([0.0, 0.001, 0.003], np.array([0.002, 0.005, 0.015]), np.zeros(3), 0.01, "max")
    assert cr.status == "crossed" and cr.value == pytest.approx(0.002)
    # the upper bound (mean + ci) reaches 1 cm earlier: 0.005 + 0.003 = 0.008 at 1 mm,
    # 0.018 at 3 mm -> 1 mm + 2 mm * (0.002 / 0.010) = 1.4 mm
    cr = crossing([0.0, 0.001, 0.003], np.array([0.002, 0.005, 0.015]), np.full(3, 0.003), 0.01, "max")
    assert cr.conservative == pytest.approx(0.0014)
    # goal min (resolution): errors fall with x; smallest x meeting 1 cm
    cr = crossing([0.25, 0.5, 1.0], np.array([0.03, 0.012, 0.004]), np.zeros(3), 0.01, "min")
    assert cr.value == pytest.approx(1.0 - 0.5 * (0.01 - 0.004) / (0.012 - 0.004))
    assert crossing([1, 2], np.array([0.001, 0.002]), np.zeros(2), 0.01).status == "all_below"
    assert crossing([1, 2], np.array([0.02, 0.03]), np.zeros(2), 0.01).status == "none_below"
    # a failed cell (+inf) stops the walk at the last good value
    cr = crossing([1, 2, 3], np.array([0.001, 0.002, np.inf]), np.zeros(3), 0.01)
    assert cr.status == "crossed" and cr.value == 2.0


def test_series_groups_by_estimator_and_other_parameters():
    rows = []
    for est in ("ukf", "smoother-batch"):
        for alt in (2.0, 3.0):
            for x in (0.002, 0.0, 0.001):
                rows.append({"estimator": est, "params": {"placement_sigma": x, "altitude": alt}, "status": "ok",
                             "rmse_3d": x + alt})
    cells = aggregate(rows, ["placement_sigma", "altitude"], metrics=("rmse_3d",))
    s = series(cells, "placement_sigma", "rmse_3d")
    assert len(s) == 4
    xs, mean, _ = s[("ukf", ("altitude", 3.0))]
    assert xs == [0.0, 0.001, 0.002]
    np.testing.assert_allclose(mean, [3.0, 3.001, 3.002])
    failed = aggregate(rows[:1] + [{**rows[1], "status": "failed", "rmse_3d": None}],
                       ["placement_sigma", "altitude"], metrics=("rmse_3d",))
    s = series(failed, "placement_sigma", "rmse_3d", failed_as_inf=True)
    assert any(math.isinf(m) for _, mean, _ in s.values() for m in mean)
