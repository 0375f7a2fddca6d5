"""Sweep configs -> run specs: a grid (and optional random samples) over simulation and
estimator parameters, N seeds per cell.

A sweep YAML has one top-level ``sweep:`` mapping (see ``configs/sweep_placement.yaml``).
:func:`load_sweep` reads it strictly into a :class:`SweepConfig`; :func:`expand` resolves
every run into fully validated configs (simulation, UKF or smoother) and gives each run a
**key**, the SHA-256 of its resolved configs, estimator and seed.  Two runs with the same key
are the same computation wherever they execute, which is what makes the results log
resumable and the rows deterministic.

Seeds: with ``common_random_numbers`` (the default), replicate ``r`` of every cell uses the
same seed ``hash(seed, r)``, so cells differ only in the swept parameter (the classic
variance reduction for sensitivity curves: e.g. the placement errors of replicate r are the
same unit draws scaled by each sigma).  Without it the seed is ``hash(cell key, r)``.

Runs are grouped into :class:`Job` s, one simulated flight each, on which every estimator of
that flight runs (simulate once, estimate several times).  The keys hash the resolved
*configs*, not the code: after changing an estimator's code, start a fresh output folder.
Only numpy and the strict config builders of the simulator, the UKF and the smoother here.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from fgloc.config import config_path, from_mapping, load_yaml, section_of
from fgloc.errors import ConfigError

ESTIMATORS = ("ukf", "smoother-batch", "smoother-fixed-lag")
#: The most runs one sweep may plan (cells x estimators x seeds): a bigger sweep is refused at
#: once, before anything is expanded, instead of planning for minutes and queueing for hours.
MAX_RUNS = 100_000
#: A sweep's name becomes its default output folder ``sweep-<name>``: a plain file name.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
SMOOTHERS = ("smoother-batch", "smoother-fixed-lag")


# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class Parameter:
    """A named sweep knob.

    target : ``"simulation"``, ``"smoother"`` or ``"ukf"`` (which config section it sets).
        path : dotted key inside that section.  applies : estimators the
        knob affects (others get ``None`` for it, so their runs are not duplicated).
    unit : SI unit of the value; display_unit, display_scale : how tables and summaries show
        it (``value * display_scale`` in ``display_unit``).
    """

    name: str
    target: str
    path: str
    unit: str = ""
    display_unit: str = ""
    display_scale: float = 1.0
    applies: tuple[str, ...] = ESTIMATORS
    label: str = ""

    def display(self, value) -> str:
        """``value`` in display units, e.g. ``'5 mm'``."""
        if isinstance(value, bool) or value is None or isinstance(value, str):
            return str(value)
        v = float(value) * self.display_scale
        text = f"{v:.3g}" if abs(v) < 1e4 else f"{v:.0f}"
        return f"{text} {self.display_unit}".strip()


#: The named knobs; any other ``simulation.a.b`` / ``smoother.a.b`` / ``ukf.a.b``
#: dotted key is accepted too.
PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    Parameter("placement_sigma", "simulation", "layout.placement_error_sigma", "m", "mm", 1e3,
              label="landmark placement error sigma"),
    Parameter("placement_yaw_sigma", "simulation", "layout.placement_yaw_sigma", "rad", "deg", 180 / math.pi,
              label="landmark yaw placement error sigma"),
    Parameter("layout", "simulation", "layout.kind", label="layout"),
    Parameter("n_landmarks", "simulation", "layout.n_landmarks", label="number of landmarks"),
    Parameter("spacing", "simulation", "layout.spacing", "m", "m", label="landmark spacing"),
    Parameter("lateral_offset", "simulation", "layout.lateral_offset", "m", "m", label="lateral offset of odd ids"),
    Parameter("altitude", "simulation", "trajectory.altitude", "m", "m", label="altitude"),
    Parameter("speed", "simulation", "trajectory.speed", "m/s", "m/s", label="speed"),
    Parameter("trajectory", "simulation", "trajectory.kind", label="trajectory"),
    Parameter("duration", "simulation", "duration", "s", "s", label="flight duration"),
    Parameter("pixel_sigma", "simulation", "detection.pixel_sigma", "px", "px", label="corner pixel noise sigma"),
    Parameter("resolution_scale", "simulation", "camera.resolution_scale", "", "x", label="image resolution scale"),
    Parameter("time_offset", "simulation", "time_offset", "s", "ms", 1e3, label="camera-telemetry time offset"),
    Parameter("o_la", "simulation", "o_la", "rad", "deg", 180 / math.pi, label="true O_LA"),
    Parameter("refinement", "smoother", "refinement.enabled", applies=SMOOTHERS, label="landmark refinement"),
    Parameter("measurement", "smoother", "measurement.model", applies=SMOOTHERS, label="measurement mode"),
    Parameter("estimate_time_offset", "smoother", "calibration.time_offset.estimate", applies=("smoother-batch",),
              label="time offset estimated"),
    Parameter("lag", "smoother", "fixed_lag.lag", "s", "s", applies=("smoother-fixed-lag",), label="fixed lag"),
    Parameter("innovation_gate", "ukf", "innovation_gate", applies=("ukf",), label="UKF innovation gate"),
)}


def parameter(name: str) -> Parameter:
    """The :class:`Parameter` called ``name`` (a named knob or a dotted config key)."""
    if name in PARAMETERS:
        return PARAMETERS[name]
    section, _, path = name.partition(".")
    if section in ("simulation", "smoother", "ukf") and re.fullmatch(r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*", path):
        applies = {"simulation": ESTIMATORS, "smoother": SMOOTHERS, "ukf": ("ukf",)}[section]
        return Parameter(name, section, path, applies=applies, label=name)
    raise ConfigError(f"unknown sweep parameter {name!r} (expected one of: {', '.join(PARAMETERS)}, "
                      "or a dotted simulation./smoother./ukf. key)")


# --------------------------------------------------------------------------- the sweep config
@dataclass(frozen=True)
class RandomConfig:
    """Optional random sampling: ``samples`` points, each parameter drawn from
    ``{uniform: [lo, hi]}``, ``{log_uniform: [lo, hi]}`` or ``{choice: [...]}`` with
    ``np.random.default_rng(seed)``; combined with every grid cell."""

    samples: int = 0
    seed: int = 0
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Headline:
    """A headline answer for the summary: the ``goal`` (``max``: the largest, ``min``: the
    smallest) value of ``parameter`` at which the mean ``metric`` stays below ``threshold``,
    interpolated linearly between the tested values; ``where`` restricts the cells (e.g.
    ``{resolution_scale: 1.0}`` for "the thesis camera").  ``text`` is formatted with
    ``{estimator}``, ``{threshold}``, ``{value}``, ``{conservative}``, ``{cell}``."""

    metric: str
    threshold: float
    parameter: str
    goal: Literal["max", "min"] = "max"
    where: dict[str, Any] = field(default_factory=dict)
    text: str = "{estimator}: to keep {metric} under {threshold}, {parameter} must be {goal_word} {value}"


@dataclass(frozen=True)
class SweepConfig:
    """The ``sweep:`` section.

    name : the sweep's name.  base : YAML with the ``simulation:`` and ``ukf:`` sections
    (default the bundled thesis_sim.yaml).  smoother : YAML with the ``smoother:`` section.
    seed : base of the per-run seeds.  seeds : replicates per cell.  common_random_numbers :
    see the module docstring.  estimators : any of ``ukf``, ``smoother-batch``,
    ``smoother-fixed-lag``.  fixed : parameters set in every run.  grid : parameter -> list of
    values (Cartesian product).  random : :class:`RandomConfig`.  ukf_noise : ``fixed``
    (the base UKF noise, tuned for the base camera) or ``scaled`` (Rm follows the simulated
    camera: range C times (pixel_sigma / base)^2 / resolution_scale^2, angle sigmas times
    (pixel_sigma / base) / resolution_scale, since metric noise is pixel noise over focal
    length).  headlines : list of :class:`Headline`.  plot_metrics : the metrics plotted
    against every swept parameter.
    """

    name: str
    base: str = "thesis_sim.yaml"
    smoother: str = "smoother.yaml"
    seed: int = 0
    seeds: int = 5
    common_random_numbers: bool = True
    estimators: tuple[str, ...] = ("ukf", "smoother-batch")
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, Any] = field(default_factory=dict)
    random: RandomConfig = field(default_factory=RandomConfig)
    ukf_noise: Literal["fixed", "scaled"] = "scaled"
    headlines: tuple[Headline, ...] = ()
    plot_metrics: tuple[str, ...] = ("rmse_3d", "orientation_deg_mean", "nees_mean")


def load_sweep(path: str | Path, seeds: int | None = None, progress: bool = False) -> "SweepPlan":
    """Read a sweep YAML strictly and expand it (:func:`expand`, with a progress bar when
    ``progress``); ``seeds`` overrides the replicate count (e.g. for a quick look)."""
    p = config_path(path)
    data = load_yaml(p)
    if set(data) != {"sweep"}:
        extra = sorted(set(data) - {"sweep"})
        raise ConfigError(f"{p}: expected exactly one top-level key 'sweep'"
                          + (f", found '{extra[0]}'" if extra else ""))
    cfg = from_mapping(SweepConfig, data["sweep"] or {}, f"{p}: sweep")
    if seeds is not None:
        cfg = dataclasses.replace(cfg, seeds=int(seeds))
    return expand(cfg, p.parent, where=f"{p}: sweep", progress=progress)


# --------------------------------------------------------------------------- runs and jobs
@dataclass(frozen=True)
class RunSpec:
    """One row of the results: an estimator on one simulated flight.

    key : hex run key.  cell : the swept parameter values (name -> value, ``None`` where the
    knob does not apply to the estimator) plus ``estimator``.  replicate, seed : the Monte
    Carlo replicate and the simulator seed.  estimator_config : the resolved UKF or smoother
    mapping."""

    key: str
    estimator: str
    cell: dict[str, Any]
    replicate: int
    seed: int
    estimator_config: dict[str, Any]


@dataclass(frozen=True)
class Job:
    """One simulated flight (``simulation`` mapping, ``seed``) and the runs on it; what a
    worker executes.  Plain data, picklable and JSON-able."""

    key: str
    simulation: dict[str, Any]
    seed: int
    runs: tuple[RunSpec, ...]


@dataclass(frozen=True)
class SweepPlan:
    """An expanded sweep: its config, every run (in execution order) grouped into jobs, and
    the swept parameter names (grid then random, in the config's order)."""

    config: SweepConfig
    jobs: tuple[Job, ...]
    swept: tuple[str, ...]
    source: str = ""

    @property
    def runs(self) -> list[RunSpec]:
        return [r for j in self.jobs for r in j.runs]

    @property
    def keys(self) -> list[str]:
        return [r.key for j in self.jobs for r in j.runs]


def _digest(obj) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def derive_seed(*parts) -> int:
    """A 32-bit seed from ``parts`` (SHA-256 of their JSON), the same on every machine."""
    return int(_digest(list(parts))[:8], 16)


def _set_dotted(mapping: dict, dotted: str, value, where: str) -> None:
    keys = dotted.split(".")
    node = mapping
    for k in keys[:-1]:
        nxt = node.get(k)
        if nxt is None:
            nxt = node[k] = {}
        if not isinstance(nxt, dict):
            raise ConfigError(f"{where}: cannot set '{dotted}': '{k}' is not a section")
        node = nxt
    node[keys[-1]] = value


def _plain(value):
    """YAML scalars/lists into JSON-stable Python values (tuples -> lists)."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def _random_points(rc: RandomConfig, where: str) -> list[dict[str, Any]]:
    if rc.samples < 0:
        raise ConfigError(f"{where}.random.samples: expected an integer >= 0, got {rc.samples}")
    if rc.samples == 0:
        return [{}]
    if not rc.parameters:
        raise ConfigError(f"{where}.random.parameters: expected at least one parameter when samples > 0")
    rng = np.random.default_rng(rc.seed)
    points = [{} for _ in range(rc.samples)]
    for name, dist in rc.parameters.items():
        parameter(name)
        w = f"{where}.random.parameters.{name}"
        if not isinstance(dist, dict) or len(dist) != 1:
            raise ConfigError(f"{w}: expected one of {{uniform: [lo, hi]}}, {{log_uniform: [lo, hi]}}, {{choice: [...]}}")
        (kind, arg), = dist.items()
        if kind in ("uniform", "log_uniform"):
            if not (isinstance(arg, list) and len(arg) == 2 and all(isinstance(a, (int, float)) for a in arg)
                    and arg[0] < arg[1]):
                raise ConfigError(f"{w}.{kind}: expected [lo, hi] with lo < hi, got {arg!r}")
            if kind == "log_uniform" and arg[0] <= 0:
                raise ConfigError(f"{w}.log_uniform: expected lo > 0, got {arg[0]!r}")
            u = rng.uniform(0.0, 1.0, rc.samples)
            vals = (arg[0] + u * (arg[1] - arg[0]) if kind == "uniform"
                    else np.exp(np.log(arg[0]) + u * (np.log(arg[1]) - np.log(arg[0]))))
            for pt, v in zip(points, vals):
                pt[name] = float(v)
        elif kind == "choice":
            if not isinstance(arg, list) or not arg:
                raise ConfigError(f"{w}.choice: expected a non-empty list, got {arg!r}")
            idx = rng.integers(0, len(arg), rc.samples)
            for pt, i in zip(points, idx):
                pt[name] = _plain(arg[int(i)])
        else:
            raise ConfigError(f"{w}: unknown distribution {kind!r} (expected uniform, log_uniform or choice)")
    return points


def _scaled_ukf_noise(ukf_map: dict, sim_cfg, base_sim_cfg) -> dict:
    """Rm of the UKF for the simulated camera (``ukf_noise: scaled``): PnP noise in metres and
    radians is pixel noise over the focal length, so range C (eq. 4.33, variance) scales with
    (pixel_sigma / f)^2 and the angle sigmas (eq. 4.34) with pixel_sigma / f."""
    px, px0 = sim_cfg.detection.pixel_sigma, base_sim_cfg.detection.pixel_sigma
    f, f0 = sim_cfg.camera.f_px, base_sim_cfg.camera.f_px
    if px <= 0 or px0 <= 0:
        return ukf_map
    k = (px / px0) * (f0 / f)
    out = copy.deepcopy(ukf_map)
    me = out.setdefault("measurement", {})
    for key, power in (("range_c", 2), ("azimuth_sigma", 1), ("elevation_sigma", 1)):
        if key in me:
            me[key] = float(me[key]) * k ** power
    return out


def expand(cfg: SweepConfig, base_dir: Path | None = None, where: str = "sweep", progress: bool = False) -> SweepPlan:
    """Resolve ``cfg`` into jobs and runs; every run's configs are built with the strict
    loaders here, so a bad value fails before any run starts (naming the key).  A plan of
    more than :data:`MAX_RUNS` runs is refused before anything is expanded; ``progress``
    shows a bar while the cells are resolved."""
    from tqdm import tqdm

    from fgloc.graph.config import SmootherConfig
    from fgloc.sim.config import sim_config_from_mapping
    from ukf_baseline.config import UkfConfig

    base_dir = Path(base_dir) if base_dir is not None else Path(".")
    if not NAME_PATTERN.fullmatch(cfg.name):
        raise ConfigError(f"{where}.name: expected a plain name of letters, digits, '.', '_' or '-' (it names the "
                          f"output folder sweep-<name>), got {cfg.name!r}")
    if cfg.seeds < 1:
        raise ConfigError(f"{where}.seeds: expected an integer >= 1, got {cfg.seeds}")
    n_cells = math.prod(len(v) if isinstance(v, list) else 1 for v in cfg.grid.values()) * max(1, cfg.random.samples)
    n_runs = n_cells * len(cfg.estimators) * cfg.seeds
    if n_runs > MAX_RUNS:
        raise ConfigError(f"{where}: {n_cells} cells x {len(cfg.estimators)} estimators x {cfg.seeds} seeds = "
                          f"{n_runs} runs, more than the {MAX_RUNS} one sweep may plan; lower seeds or split the sweep")
    if not cfg.estimators:
        raise ConfigError(f"{where}.estimators: expected at least one of {list(ESTIMATORS)}")
    for e in cfg.estimators:
        if e not in ESTIMATORS:
            raise ConfigError(f"{where}.estimators: unknown estimator {e!r} (expected {', '.join(ESTIMATORS)})")
    base_path, smoother_path = _find_config(cfg.base, base_dir), _find_config(cfg.smoother, base_dir)
    base = load_yaml(base_path)
    sim_base = section_of(base, "simulation", base_path)
    ukf_base = section_of(base, "ukf", base_path)
    smoother_base = section_of(load_yaml(smoother_path), "smoother", smoother_path)
    base_sim_cfg = sim_config_from_mapping(copy.deepcopy(sim_base), f"{base_path}: simulation", base_path.parent)

    for name, values in cfg.grid.items():
        parameter(name)
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}.grid.{name}: expected a non-empty list of values, got {values!r}")
    for name in cfg.fixed:
        parameter(name)
    from fgloc.sweep.job import METRICS
    known = set(METRICS) | {"runtime_s"}
    for i, h in enumerate(cfg.headlines):
        parameter(h.parameter)
        if h.metric not in known:
            raise ConfigError(f"{where}.headlines[{i}].metric: unknown metric {h.metric!r} "
                              f"(expected one of: {', '.join(sorted(known))})")
    for m in cfg.plot_metrics:
        if m not in known:
            raise ConfigError(f"{where}.plot_metrics: unknown metric {m!r} (expected one of: {', '.join(sorted(known))})")
    grid_names = list(cfg.grid)
    grid_points = [dict(zip(grid_names, combo)) for combo in itertools.product(*(cfg.grid[n] for n in grid_names))]
    rand_points = _random_points(cfg.random, where)
    swept = tuple(grid_names + [n for n in cfg.random.parameters if n not in grid_names and cfg.random.samples])

    cells: list[dict[str, Any]] = []
    for gp in grid_points:
        for rp in rand_points:
            cells.append({**{k: _plain(v) for k, v in cfg.fixed.items()}, **{k: _plain(v) for k, v in gp.items()}, **rp})

    # resolve (and validate) every distinct cell x estimator once, grouped by simulated flight
    sims: dict[str, dict] = {}                           # sim digest -> resolved simulation mapping
    runs_of: dict[str, dict[str, tuple]] = {}            # sim digest -> {run digest: (estimator, cell, config)}
    for values in tqdm(cells, desc="planning", unit="cell", disable=(not progress or len(cells) < 50) or None,
                       leave=False):
        sim_map = copy.deepcopy(sim_base)
        est_maps = {est: copy.deepcopy(ukf_base if est == "ukf" else smoother_base) for est in cfg.estimators}
        for name, v in values.items():
            prm = parameter(name)
            if prm.name == "layout" and isinstance(v, str) and v not in ("thesis", "sparse", "grid", "file"):
                _set_dotted(sim_map, "layout.kind", "file", where)       # a landmarks.yaml
                path = Path(v) if Path(v).is_absolute() else (base_dir / v).resolve()
                if not path.is_file():
                    raise ConfigError(f"{where}.layout: {v!r} is neither thesis, sparse, grid nor an existing "
                                      f"landmarks.yaml ({path} not found)")
                _set_dotted(sim_map, "layout.path", str(path), where)
                continue
            if prm.target == "simulation":
                _set_dotted(sim_map, prm.path, v, f"{where}.{name}")
                continue
            # an estimator knob sets only the configs of the estimators it applies to: the others'
            # runs keep their keys (e.g. the batch smoother is not re-run for every fixed lag)
            for est, est_map in est_maps.items():
                if est in prm.applies and (est == "ukf") == (prm.target == "ukf"):
                    _set_dotted(est_map, prm.path, v, f"{where}.{name}")
        sim_cfg = sim_config_from_mapping(sim_map, f"{where} (simulation with {_short(values)})", base_path.parent)
        sim_resolved = _plain(dataclasses.asdict(sim_cfg))
        sim_digest = _digest(sim_resolved)
        sims.setdefault(sim_digest, sim_resolved)
        group = runs_of.setdefault(sim_digest, {})
        for est in cfg.estimators:
            cell = {n: (values.get(n) if est in parameter(n).applies else None) for n in swept}
            cell["estimator"] = est
            if est == "ukf":
                um = est_maps[est]
                um = _scaled_ukf_noise(um, sim_cfg, base_sim_cfg) if cfg.ukf_noise == "scaled" else um
                est_cfg = from_mapping(UkfConfig, um, f"{where} (ukf with {_short(values)})")
            else:
                est_cfg = from_mapping(SmootherConfig, est_maps[est], f"{where} (smoother with {_short(values)})")
            est_resolved = _plain(dataclasses.asdict(est_cfg))
            run_digest = _digest({"simulation": sim_digest, "estimator": est, "config": est_resolved})
            group.setdefault(run_digest, (est, cell, est_resolved))

    # one job per flight and replicate (every run on a flight shares its seed), replicate-major:
    # a partial sweep covers every cell
    jobs: list[Job] = []
    for r in range(cfg.seeds):
        for sim_digest, runs in runs_of.items():
            seed = (derive_seed("seed", cfg.seed, r) if cfg.common_random_numbers
                    else derive_seed("seed", cfg.seed, sim_digest, r))
            specs = tuple(RunSpec(key=_digest({"run": rd, "seed": seed})[:20], estimator=est, cell=cell, replicate=r,
                                  seed=seed, estimator_config=est_resolved)
                          for rd, (est, cell, est_resolved) in runs.items())
            jobs.append(Job(key=_digest({"sim": sim_digest, "seed": seed})[:20], simulation=sims[sim_digest],
                            seed=seed, runs=specs))
    return SweepPlan(config=cfg, jobs=tuple(jobs), swept=swept, source=str(where))


def _find_config(name: str, base_dir: Path) -> Path:
    """A config named in a sweep file: an absolute path, a file beside the sweep file, or
    whatever :func:`fgloc.config.config_path` finds (e.g. a bundled config)."""
    if not Path(name).is_absolute() and (base_dir / name).is_file():
        return config_path(base_dir / name)
    return config_path(name)


def _short(values: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items()) or "the base values"
