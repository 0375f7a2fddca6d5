"""The landmark planner: the simulator's visibility rule, hand-computed footprint limits,
the spacing suggestion and the CLI."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fgloc.flight import Landmark, LandmarkMap
from fgloc.plan import (PlanConfig, level_attitude, load_plan_config, path_coverage, suggest_spacing,
                        thesis_camera, visible_counts)
from fgloc.sim.sensors import sheet_visible, visible_landmarks

CFG = PlanConfig(grid_step=0.2)


def _one(x=0.0, y=0.0, yaw=0.0):
    return LandmarkMap(square_size=0.07, squares=(4, 5), id_bits=4,
                       landmarks=(Landmark(id=0, position=np.array([x, y, 0.0]), yaw=yaw),))


def test_defaults_equal_the_shipped_config():
    assert load_plan_config() == PlanConfig()


def test_counts_equal_the_simulators_rule_on_random_poses():
    from fgloc.sim import load_sim_config
    from fgloc.sim.layouts import make_layout
    cam = thesis_camera()
    lm = make_layout(load_sim_config().layout)
    rng = np.random.default_rng(4)
    n = 60
    p = np.column_stack([rng.uniform(-1, 2, n), rng.uniform(-1, 8, n), rng.uniform(1.0, 5.0, n)])
    R = np.stack([level_attitude(rng.uniform(-np.pi, np.pi), *rng.normal(0, 0.15, 2)) for _ in range(n)])
    ours = visible_counts(cam, lm, p, R)
    # the reference: the simulator's one-landmark, one-pose form of the rule
    ref = np.array([sum(sheet_visible(cam, lm, m.id, R[k], p[k]) for m in lm.landmarks) for k in range(n)])
    np.testing.assert_array_equal(ours, [len(visible_landmarks(cam, lm, R[k], p[k])) for k in range(n)])
    np.testing.assert_array_equal(ours, ref)
    assert ours.max() >= 3                               # the sample is not trivially empty


def test_footprint_edges_by_hand():
    # Level body heading +Y_L at 3 m.  Thesis mount: image u runs along -X_L, so a point at
    # X_L offset dx lands at u = cx - f dx / h; u must lie in [-0.5, w - 0.5] (cx = 1296, w = 2592).
    # The sheet spans x in [-0.0785, 0.2185] m of its corner 0 (spec section 3 geometry), so
    # with the landmark at the origin the camera X range is [0.2185 - 1296.5 h/f, -0.0785 + 1295.5 h/f].
    cam = thesis_camera()
    f, h = cam.K[0, 0], 3.0
    lo, hi = 0.2185 - 1296.5 * h / f, -0.0785 + 1295.5 * h / f
    R = level_attitude(math.pi / 2)
    xs = np.array([lo - 1e-3, lo + 1e-3, 0.0, hi - 1e-3, hi + 1e-3])
    p = np.column_stack([xs, np.full(5, 0.08), np.full(5, h)])
    np.testing.assert_array_equal(visible_counts(cam, _one(), p, R), [0, 1, 1, 1, 0])


def test_suggested_spacing_matches_the_along_track_window():
    # Along track (image v, rows): corner-0 positions that keep the 0.42 m tall sheet inside
    # the image form a window of length L = (1944 h / f) - 0.42 m; the staggered pattern puts
    # a sheet every s / 2 along Y, so at least floor(L / (s/2)) are always in view:
    # three need s <= 2 L / 3 (cross track the two columns fit easily at 1 m offset).
    cam = thesis_camera()
    h = 3.0
    L = 1944 * h / cam.K[1, 1] - 0.42
    s_max = 2 * L / 3
    sug = suggest_spacing(cam, h, PlanConfig(tilt_deg=3.0, grid_step=0.25, spacing_max=2.0))
    assert sug.level_spacing == pytest.approx(math.floor(s_max * 100) / 100, abs=1e-9)
    assert sug.spacing <= sug.level_spacing and sug.lateral_tolerance > 0
    assert sug.footprint[1] == pytest.approx(1944 * h / cam.K[1, 1])
    # the thesis layout (1 m at 3 m, section 7.1) is inside the suggestion; higher flies sparser
    assert sug.spacing >= 1.0
    assert suggest_spacing(cam, 4.0, PlanConfig(tilt_deg=0.0, grid_step=0.5, spacing_max=2.0)).level_spacing > sug.level_spacing


def test_path_coverage_counts_and_gaps():
    cam = thesis_camera()
    lm = LandmarkMap(square_size=0.07, squares=(4, 5), id_bits=4,
                     landmarks=tuple(Landmark(id=i, position=np.array([0.0, 0.5 * i, 0.0])) for i in range(6)))
    # fly along the column at 3 m, then far away sideways (nothing in view) for 2 s
    t = np.array([0.0, 6.0, 8.0])
    p = np.array([[0.07, -1.0, 3.0], [0.07, 3.5, 3.0], [10.07, 3.5, 3.0]])
    pc = path_coverage(lm, cam, t, p, None, CFG)
    assert len(pc.t) == 41 and pc.counts.max() >= 3
    assert 0 < pc.share < 1
    assert pc.longest_gap_m >= 5.0                     # most of the sideways leg sees nothing


def test_plan_cli_writes_the_map(tmp_path, capsys):
    from fgloc.cli import main
    from fgloc.flight import write_landmarks
    from fgloc.sim import load_sim_config
    from fgloc.sim.layouts import make_layout
    lm_path = write_landmarks(make_layout(load_sim_config().layout.__class__(n_landmarks=7)), tmp_path / "landmarks.yaml")
    cfg = tmp_path / "plan.yaml"
    cfg.write_text("plan:\n  grid_step: 0.2\n  tilt_deg: 0.0\n  spacing_max: 2.0\n")
    path = tmp_path / "path.csv"
    path.write_text("t,x,y,z\n0,0.5,0,3\n5,0.5,3,3\n")
    assert main(["plan", str(lm_path), "--altitude", "3", "--path", str(path), "--config", str(cfg),
                 "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "suggested spacing" in out and "path: >= 3 in view" in out
    d = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert 0 < d["share_of_layout_with_min_visible"] <= 1 and d["path"]["samples"] == 26
    assert (tmp_path / "o" / "coverage.png").stat().st_size > 1000
    assert main(["plan", str(lm_path), "--altitude", "-2", "--out", str(tmp_path / "o")]) == 1
    assert "--altitude" in capsys.readouterr().err
    assert main(["plan", str(tmp_path / "missing.yaml"), "--altitude", "3"]) == 1
