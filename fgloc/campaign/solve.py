"""The campaign's joint MAP: Levenberg-Marquardt over the shared variables, each flight a job.

Every flight is first solved alone (the batch smoother, :func:`fgloc.graph.smoother.smooth`):
its solution starts the campaign's local variables, its gate's rejections and its pinned
(unobservable) calibration components carry over, and it is the "solo" column of the table.

Then, per iteration: every flight linearises its own graph at the current point and
eliminates its own variables onto the shared ones (:mod:`fgloc.campaign.flightjob`),
returning its cost and reduced information ``(H_f, eta_f)``; the coordinator adds the shared
variables' priors (once for the campaign: the site's landmarks.yaml with its placement sigma,
the drone's camera.yaml with the lens's calibration sigma), solves ``(H + lambda I) ds = eta``
(damping on the shared variables only; each flight's own step follows by back-substitution,
undamped), and asks every flight for its cost at the trial point (the same job linearises
there, so an accepted step costs no second pass).  A step is accepted when the cost falls by
more than :data:`fgloc.graph.smoother.MIN_MODEL_FIDELITY` of the linear model's prediction,
as in GTSAM's ``LevenbergMarquardtOptimizer``; the stopping rule is ``gtsam.checkConvergence``
on the configured tolerances.  At convergence the point is the MAP of the whole campaign
(the gradient of every flight's cost and the priors sums to zero); a test compares it with
one GTSAM graph of all flights solved by ``gtsam.LevenbergMarquardtOptimizer``.

Every job's result is a file named by its linearisation point (a hash chain of the shared
values), so a run killed and restarted recomputes nothing it finished: the coordinator's
arithmetic is repeated, the flights' work is read back.
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import gtsam
import numpy as np
from tqdm import tqdm

from fgloc.campaign.config import Campaign
from fgloc.campaign.executor import Executor
from fgloc.campaign.flightjob import FlightSpec, flight_job, point_key, position_rmse, setup_job
from fgloc.errors import ConfigError, EstimationError
from fgloc.graph.config import SmootherConfig, load_smoother_config
from fgloc.graph.keys import SITE_STRIDE, GraphKeys
from fgloc.graph.smoother import MIN_MODEL_FIDELITY, lm_params

#: The campaign's own outputs, inside the campaign folder; each flight's in FLIGHT/out/campaign/.
OUT_DIR = Path("out") / "campaign"


@dataclass
class SharedLayout:
    """The shared variables: ordered keys, their dimensions and offsets in the shared vector,
    their priors (mean, sigma) and which flights touch each."""

    keys: list[int]
    dims: list[int]
    mean: np.ndarray
    sigma: np.ndarray
    flight_keys: list[list[int]]

    def __post_init__(self):
        self.offset = dict(zip(self.keys, np.concatenate([[0], np.cumsum(self.dims)[:-1]]).astype(int)))

    @property
    def size(self) -> int:
        return int(sum(self.dims))

    def slice(self, key) -> slice:
        o = int(self.offset[key])
        return slice(o, o + self.dims[self.keys.index(key)])

    def index(self, keys) -> np.ndarray:
        return np.concatenate([np.arange(self.slice(k).start, self.slice(k).stop) for k in keys]).astype(int) \
            if keys else np.zeros(0, int)

    def values(self, s: np.ndarray, keys) -> dict:
        return {k: s[self.slice(k)].copy() for k in keys}


@dataclass
class CampaignResult:
    shared: np.ndarray
    covariance: np.ndarray
    layout: SharedLayout
    point: str
    cost: float
    iterations: int
    trials: int
    stop: str
    specs: list
    per_flight: list = field(default_factory=list)
    computed: int = 0
    reused: int = 0
    iteration_s: list = field(default_factory=list)
    last: list = field(default_factory=list)      # each flight's job result at the final point


# --------------------------------------------------------------------------- solo
def solo_job(name: str, folder: str, config: SmootherConfig, out_dir: str) -> dict:
    """The flight solved alone (batch smoother), its outputs in ``out_dir`` and its start for
    the campaign in ``out_dir/start.npz``; read back when already there."""
    from fgloc.runs import input_fingerprint
    out = Path(out_dir)
    start_file = out / "start.npz"
    info_file = out / "solo.json"
    inputs = input_fingerprint(folder) + " " + hashlib.sha1(repr(config).encode()).hexdigest()
    if start_file.exists() and info_file.exists():
        saved = json.loads(info_file.read_text())
        if saved.get("inputs") == inputs:                    # the same flight and config: reuse it
            with np.load(start_file) as z:
                start = {k: z[k] for k in z.files}
            return dict(saved, start=start, computed=False)
    from fgloc.atomic import write_bytes, write_text
    from fgloc.flight import read_flight
    from fgloc.graph.smoother import smooth
    from fgloc.runs import write_run
    import io

    flight = read_flight(folder)
    t0 = time.perf_counter()
    tr = smooth(flight, config, progress=False)
    solve_s = time.perf_counter() - t0
    info = tr.info
    cal = dict(info.get("calibration") or {})
    start = {"R_L_B": tr.R_L_B, "p_L": tr.p_L, "o_la": np.array(tr.o_la)}
    for k in ("time_offset", "velocity_latency", "camera_misalignment"):
        if k in cal:
            start[k] = np.asarray(cal[k], float)
    out.mkdir(parents=True, exist_ok=True)
    write_run(flight, tr, out / "smoother-batch")
    summary = {"name": name, "inputs": inputs, "solve_s": solve_s, "rejected_rows": list(info.get("rejected_rows", [])),
               "calibration_pinned": dict(info.get("calibration_pinned") or {}), "calibration": cal,
               "o_la": float(tr.o_la), "position_rmse": position_rmse(tr, flight), "warnings": list(info.get("warnings", []))}
    buf = io.BytesIO()
    np.savez(buf, **start)
    write_bytes(start_file, buf.getvalue())
    from fgloc.flight import json_safe
    write_text(info_file, json.dumps(json_safe(summary), indent=1))
    return dict(summary, start=start, computed=True)


# --------------------------------------------------------------------------- the joint solve
def flight_specs(campaign: Campaign, config: SmootherConfig, solos: list[dict], cache: Path) -> list[FlightSpec]:
    return [FlightSpec(name=f.name, folder=str(f.folder), config=config,
                       keys=GraphKeys(flight=f.index, site=f.site_index, drone=f.drone_index),
                       start=solo["start"], rejected=tuple(int(r) for r in solo["rejected_rows"]),
                       pinned={k: list(v) for k, v in solo["calibration_pinned"].items()},
                       cache=str(cache), mount_mean_sigma=f.mount_mean_sigma)
            for f, solo in zip(campaign.flights, solos)]


def shared_layout(specs: list[FlightSpec], setups: list[dict], campaign: Campaign | None = None) -> SharedLayout:
    """Merge the flights' shared keys and priors; flights of one site (drone) must declare the
    same landmarks (lens) - a disagreement is a ConfigError naming both flights."""
    prior: dict[int, tuple] = {}
    owner: dict[int, str] = {}
    for spec, st in zip(specs, setups):
        for key, (mean, sigma) in st["priors"].items():
            mean, sigma = np.asarray(mean, float), np.asarray(sigma, float)
            if key in prior:
                m0, s0 = prior[key]
                if not (np.allclose(m0, mean, rtol=0, atol=1e-9) and np.allclose(s0, sigma, rtol=1e-9, atol=0)):
                    raise ConfigError(f"{spec.folder}: its {_describe(key)} ({_fmt(mean)} +- {_fmt(sigma)}) disagrees "
                                      f"with flight {owner[key]}'s ({_fmt(m0)} +- {_fmt(s0)}); flights of one "
                                      "site (drone) share one landmarks.yaml (camera.yaml)")
            else:
                prior[key], owner[key] = (mean, sigma), spec.name
    keys = sorted(prior)
    dims = [len(prior[k][0]) for k in keys]
    return SharedLayout(keys=keys, dims=dims, mean=np.concatenate([prior[k][0] for k in keys]),
                        sigma=np.concatenate([prior[k][1] for k in keys]),
                        flight_keys=[list(st["shared_keys"]) for st in setups])


def _fmt(a) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in np.ravel(a)) + "]"


def _describe(key) -> str:
    sym = gtsam.Symbol(key)
    c, i = chr(sym.chr()), sym.index()
    if c == "l":
        return f"landmark {i % SITE_STRIDE} position (landmarks.yaml)"
    if c == "y":
        return f"landmark {i % SITE_STRIDE} yaw (landmarks.yaml)"
    if c == "k":
        return "lens (camera.yaml K, dist; calibration.intrinsics.prior_sigma)"
    if c == "n":
        return "mount mean prior (calibration.misalignment.prior_sigma)"
    return "readout time (camera.yaml readout_time)"


def _prior_terms(layout: SharedLayout, s: np.ndarray):
    w = 1.0 / layout.sigma ** 2
    r = s - layout.mean
    return 0.5 * float(np.sum(w * r * r)), np.diag(w), -w * r


def _sum(layout: SharedLayout, results: list[dict], s: np.ndarray):
    cost, H, eta = _prior_terms(layout, s)
    H = H.copy()
    eta = eta.copy()
    lin0 = 0.0
    for keys, r in zip(layout.flight_keys, results):
        idx = layout.index(keys)
        H[np.ix_(idx, idx)] += r["H"]
        eta[idx] += r["eta"]
        cost += r["cost"]
        lin0 += r["e0"] - r["c"]
    return cost, H, eta, lin0


def _jobs(specs, layout, point, parent, s, step):
    return [(spec, point, parent, layout.values(s, keys),
             None if step is None else step[layout.index(keys)])
            for spec, keys in zip(specs, layout.flight_keys)]


def joint_solve(specs: list[FlightSpec], layout: SharedLayout, executor: Executor, config: SmootherConfig,
                salt: str = "", progress: bool = False, stop_after_jobs: int | None = None) -> CampaignResult:
    """Levenberg-Marquardt over the shared variables (module doc).  ``stop_after_jobs``: raise
    KeyboardInterrupt once that many flight linearisations were computed (tests of resuming)."""
    p = lm_params(config.optimizer)
    lam, factor = p.getlambdaInitial(), p.getlambdaFactor()
    lower, upper = p.getlambdaLowerBound(), p.getlambdaUpperBound()
    rel_tol, abs_tol, err_tol = p.getRelativeErrorTol(), p.getAbsoluteErrorTol(), p.getErrorTol()
    counts = {"computed": 0, "reused": 0}

    def run(point, parent, s, step):
        out = executor.map(flight_job, _jobs(specs, layout, point, parent, s, step))
        for r in out:
            counts["computed" if r["computed"] else "reused"] += 1
        if stop_after_jobs is not None and counts["computed"] >= stop_after_jobs:
            raise KeyboardInterrupt("stopped after the requested number of linearisations")
        return out

    s = layout.mean.copy()
    point = point_key(None, layout.values(s, layout.keys), salt)
    results = run(point, None, s, None)
    err, H, eta, lin0 = _sum(layout, results, s)
    if not np.isfinite(err):
        raise EstimationError(f"campaign: the cost at the flights' solo solutions is {err}")
    it = trials = 0
    stop = "converged"
    times = []
    bar = tqdm(total=p.getMaxIterations(), desc="campaign", unit="it", disable=not progress or None, leave=False)
    eye = np.eye(layout.size)
    while True:
        t_it = time.perf_counter()
        current = err
        while True:
            trials += 1
            try:
                ds = np.linalg.solve(H + lam * eye, eta)
            except np.linalg.LinAlgError:
                ds = None
            accepted = halt = False
            if ds is not None:
                # linear model: sum_f [e0_f - q_f(ds)] + the prior's exact quadratic decrease
                lin_change = lin0 + float(ds @ eta - 0.5 * ds @ H @ ds)
                if lin_change >= 0:
                    s_new = s + ds
                    new_point = point_key(point, layout.values(s_new, layout.keys), salt)
                    new_results = run(new_point, point, s_new, ds)
                    new_err, H_n, eta_n, lin0_n = _sum(layout, new_results, s_new)
                    change = err - new_err
                    lin_old = err
                    if lin_change > np.finfo(float).eps * lin_old:
                        accepted = np.isfinite(new_err) and change / lin_change > MIN_MODEL_FIDELITY
                    halt = abs(change) < rel_tol * err
            if accepted:
                s, point, results = s_new, new_point, new_results
                err, H, eta, lin0 = new_err, H_n, eta_n, lin0_n
                lam = max(lower, lam / factor)
                it += 1
                bar.update(1)
                break
            if halt:
                break
            lam *= factor
            if lam >= upper:
                stop = "lambda_upper_bound"
                break
        times.append(time.perf_counter() - t_it)
        if stop == "lambda_upper_bound":
            break
        if it >= p.getMaxIterations():
            stop = "max_iterations"
            break
        if gtsam.checkConvergence(rel_tol, abs_tol, err_tol, current, err):
            break
    bar.close()
    try:
        cov = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        raise EstimationError("campaign: the shared variables' information is singular") from None
    return CampaignResult(shared=s, covariance=cov, layout=layout, point=point, cost=err, iterations=it,
                          trials=trials, stop=stop, specs=specs, computed=counts["computed"],
                          reused=counts["reused"], iteration_s=times, last=results)


def campaign_salt(campaign: Campaign, config: SmootherConfig, specs: list[FlightSpec]) -> str:
    """What names the campaign's linearisation points besides the shared values: the config,
    the flights and their solo starts (a changed flight or config starts a new chain)."""
    h = hashlib.sha1(repr(config).encode())
    for spec in specs:
        h.update(spec.name.encode())
        h.update(repr(spec.keys).encode())
        for k in sorted(spec.start):
            h.update(np.ascontiguousarray(spec.start[k], float).tobytes())
        h.update(repr(spec.rejected).encode())
        h.update(repr(sorted(spec.pinned.items())).encode())
    return h.hexdigest()[:16]


def prepare(campaign: Campaign, config: SmootherConfig, executor: Executor, out: Path):
    """Every flight solved alone (on ``executor``), their specs and the shared layout:
    (solos, specs, layout, salt, seconds the solo solves took on the executor)."""
    t0 = time.perf_counter()
    solos = executor.map(solo_job, [(f.name, str(f.folder), config, str(out / "solo" / f.name))
                                    for f in campaign.flights])
    solo_wall = time.perf_counter() - t0
    specs = flight_specs(campaign, config, solos, out / "points")
    setups = executor.map(setup_job, [(s,) for s in specs])
    layout = shared_layout(specs, setups, campaign)
    return solos, specs, layout, campaign_salt(campaign, config, specs), solo_wall


def joint_graph(specs: list[FlightSpec], layout: SharedLayout):
    """(graph, initial values): ONE GTSAM graph of every flight of the campaign (each flight's
    keys its own, the shared keys shared) with the shared priors once - the problem
    :func:`joint_solve` solves, for checking it with ``gtsam.LevenbergMarquardtOptimizer``."""
    from fgloc.campaign.flightjob import model_of
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    for spec in specs:
        m = model_of(spec)
        graph.push_back(m.graph)
        values.insert(m.start)
    for key in layout.keys:
        sl = layout.slice(key)
        mean, sigma = layout.mean[sl], layout.sigma[sl]
        noise = gtsam.noiseModel.Diagonal.Sigmas(sigma)
        if len(mean) == 3:                                  # landmarks, mount mean: Point3
            graph.add(gtsam.PriorFactorPoint3(key, mean, noise))
        else:
            graph.add(gtsam.PriorFactorVector(key, mean, noise))
        values.insert(key, mean.copy())
    return graph, values


def local_solution(spec: FlightSpec, point: str) -> gtsam.Values:
    """A flight's own variables at a linearisation point (from its file)."""
    from fgloc.campaign.flightjob import _local_arrays, arrays_to_values, load_point, model_of
    saved = load_point(spec, point)
    if saved is None:
        raise KeyError(f"{spec.name}: no linearisation at point {point}")
    return arrays_to_values(_local_arrays(saved), model_of(spec).local_keys)
