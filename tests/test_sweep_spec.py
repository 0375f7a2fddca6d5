"""Sweep configs -> runs: counts, run keys, seeds, random sampling, strict errors."""
from __future__ import annotations


import pytest

from fgloc.config import from_mapping
from fgloc.errors import ConfigError
from fgloc.sweep import SweepConfig, derive_seed, expand, load_sweep


def _cfg(**kw) -> SweepConfig:
    base = {"name": "t", "seeds": 2, "estimators": ["ukf", "smoother-batch"], "fixed": {"duration": 14.0},
            "grid": {"placement_sigma": [0.0, 0.002]}}
    base.update(kw)
    return from_mapping(SweepConfig, base, "sweep")


def test_grid_times_seeds_times_estimators():
    plan = expand(_cfg())
    assert len(plan.runs) == 2 * 2 * 2
    assert len(plan.jobs) == 2 * 2                     # one simulated flight per cell and seed
    assert len(set(plan.keys)) == len(plan.keys)
    assert plan.swept == ("placement_sigma",)
    # replicate-major order: every cell of replicate 0 comes before any of replicate 1
    reps = [r.replicate for r in plan.runs]
    assert reps == sorted(reps)


def test_smoother_only_knob_does_not_duplicate_ukf_runs():
    plan = expand(_cfg(grid={"placement_sigma": [0.0, 0.002], "refinement": [False, True]}))
    ukf = [r for r in plan.runs if r.estimator == "ukf"]
    smo = [r for r in plan.runs if r.estimator == "smoother-batch"]
    assert len(ukf) == 2 * 2 and len(smo) == 2 * 2 * 2
    assert all(r.cell["refinement"] is None for r in ukf)
    assert {r.cell["refinement"] for r in smo} == {False, True}
    assert {r.estimator_config["refinement"]["enabled"] for r in smo} == {False, True}


def test_knob_of_one_smoother_does_not_duplicate_the_others_runs():
    """``lag`` applies to the fixed-lag smoother only: the batch smoother runs once per seed
    (not once per lag, which would count the same run twice in its cell), with the bundled
    lag in its config; the fixed-lag runs carry each swept lag."""
    plan = expand(_cfg(estimators=["smoother-batch", "smoother-fixed-lag"], grid={"lag": [1.0, 3.0]}))
    batch = [r for r in plan.runs if r.estimator == "smoother-batch"]
    lag = [r for r in plan.runs if r.estimator == "smoother-fixed-lag"]
    assert len(batch) == 2 and len(lag) == 2 * 2
    assert sorted(r.replicate for r in batch) == [0, 1] and all(r.cell["lag"] is None for r in batch)
    from fgloc.config import config_path, load_yaml
    bundled = load_yaml(config_path("smoother.yaml"))["smoother"]["fixed_lag"]["lag"]
    assert bundled not in (1.0, 3.0)
    assert {r.estimator_config["fixed_lag"]["lag"] for r in batch} == {bundled}
    assert sorted((r.replicate, r.estimator_config["fixed_lag"]["lag"]) for r in lag) == \
        [(0, 1.0), (0, 3.0), (1, 1.0), (1, 3.0)]


def test_keys_are_stable_and_follow_the_resolved_configs():
    a, b = expand(_cfg()), expand(_cfg())
    assert a.keys == b.keys
    # more seeds keep the existing keys (a sweep can be extended and resumed)
    c = expand(_cfg(seeds=3))
    assert set(a.keys) < set(c.keys)
    # a different value of anything that changes a run changes its key
    d = expand(_cfg(fixed={"duration": 15.0}))
    assert not set(a.keys) & set(d.keys)
    # the same value reached through a dotted key is the same run
    e = expand(_cfg(fixed={"simulation.duration": 14.0}))
    assert set(e.keys) == set(a.keys)


def test_common_random_numbers_share_seeds_across_cells():
    plan = expand(_cfg())
    for r in plan.runs:
        assert r.seed == derive_seed("seed", 0, r.replicate)
    assert len({r.seed for r in plan.runs}) == 2
    indep = expand(_cfg(common_random_numbers=False))
    assert len({r.seed for r in indep.runs}) == 4      # per cell and replicate
    assert derive_seed("seed", 0, 1) == derive_seed("seed", 0, 1) != derive_seed("seed", 0, 2)


def test_scaled_ukf_noise_follows_the_camera():
    plan = expand(_cfg(grid={"resolution_scale": [1.0, 2.0], "pixel_sigma": [0.0465, 0.093]}))
    rm = {(r.cell["resolution_scale"], r.cell["pixel_sigma"]): r.estimator_config["measurement"]
          for r in plan.runs if r.estimator == "ukf" and r.replicate == 0}
    base = rm[(1.0, 0.0465)]
    assert base["range_c"] == pytest.approx(1.5e-8)   # the thesis camera: thesis_sim.yaml's Rm
    # twice the pixels over the same field of view: metric noise halves -> C / 4, angles / 2
    assert rm[(2.0, 0.0465)]["range_c"] == pytest.approx(base["range_c"] / 4)
    assert rm[(2.0, 0.0465)]["azimuth_sigma"] == pytest.approx(base["azimuth_sigma"] / 2)
    assert rm[(1.0, 0.093)]["elevation_sigma"] == pytest.approx(base["elevation_sigma"] * 2)
    fixed = expand(_cfg(grid={"resolution_scale": [2.0]}, ukf_noise="fixed"))
    assert [r for r in fixed.runs if r.estimator == "ukf"][0].estimator_config["measurement"]["range_c"] == pytest.approx(1.5e-8)


def test_random_sampling_is_deterministic_and_in_range():
    cfg = _cfg(grid={}, random={"samples": 5, "seed": 3, "parameters": {
        "placement_sigma": {"log_uniform": [1e-4, 1e-2]}, "altitude": {"uniform": [2.5, 3.5]},
        "refinement": {"choice": [False, True]}}}, seeds=1)
    a, b = expand(cfg), expand(cfg)
    assert a.keys == b.keys
    cells = [r.cell for r in a.runs if r.estimator == "smoother-batch"]
    assert len(cells) == 5
    assert all(1e-4 <= c["placement_sigma"] <= 1e-2 and 2.5 <= c["altitude"] <= 3.5 for c in cells)
    assert set(a.swept) == {"placement_sigma", "altitude", "refinement"}


@pytest.mark.parametrize("change, match", [
    ({"grid": {"nonsense": [1]}}, "unknown sweep parameter 'nonsense'"),
    ({"grid": {"placement_sigma": [-0.001]}}, "placement_error_sigma"),
    ({"grid": {"placement_sigma": 0.001}}, "grid.placement_sigma: expected a non-empty list"),
    ({"estimators": ["kalman"]}, "unknown estimator 'kalman'"),
    ({"seeds": 0}, "seeds: expected an integer >= 1"),
    ({"grid": {"smoother.robust.kernel": ["tukey"]}}, "robust.kernel"),
    ({"plot_metrics": ["speed"]}, "unknown metric 'speed'"),
    ({"random": {"samples": 2, "parameters": {"altitude": {"normal": [3, 1]}}}}, "unknown distribution"),
])
def test_bad_sweep_configs_name_the_key(change, match):
    with pytest.raises(ConfigError, match=match):
        expand(_cfg(**change))


def test_bundled_configs_load(tmp_path):
    for name in ("sweep_placement", "sweep_landmarks", "sweep_resolution", "sweep_tiny"):
        plan = load_sweep(name, seeds=1)
        assert plan.runs and plan.config.headlines
    bad = tmp_path / "bad.yaml"
    bad.write_text("sweep:\n  name: x\n  grid: {altitude: [3.0]}\n  colour: red\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: line 4: sweep: unknown key 'colour'"):
        load_sweep(bad)
    bad.write_text("name: x\n")
    with pytest.raises(ConfigError, match="top-level key 'sweep'"):
        load_sweep(bad)


def test_layout_values_and_landmarks_files(tmp_path):
    from fgloc.flight import write_landmarks
    from fgloc.sim.config import LayoutConfig
    from fgloc.sim.layouts import make_layout
    write_landmarks(make_layout(LayoutConfig(kind="grid", n_landmarks=9, spacing=0.8)), tmp_path / "field.yaml")
    plan = expand(_cfg(grid={"layout": ["thesis", "sparse", "field.yaml"]}, seeds=1), base_dir=tmp_path)
    layouts = {(j.simulation["layout"]["kind"], j.simulation["layout"]["path"]) for j in plan.jobs}
    assert layouts == {("thesis", None), ("sparse", None), ("file", str((tmp_path / "field.yaml").resolve()))}
    with pytest.raises(ConfigError, match="layout: 'missing.yaml' is neither"):
        expand(_cfg(grid={"layout": ["missing.yaml"]}, seeds=1), base_dir=tmp_path)


def test_time_offset_knob_reaches_the_smoothers_calibration():
    from fgloc.config import from_mapping
    from fgloc.graph import SmootherConfig
    plan = expand(_cfg(grid={"estimate_time_offset": [False, True]}))
    got = {r.cell["estimate_time_offset"]: from_mapping(SmootherConfig, r.estimator_config, "smoother")
           for r in plan.runs if r.estimator == "smoother-batch"}
    assert {k: v.calibration.time_offset.estimate for k, v in got.items()} == {False: False, True: True}
