"""The factor-graph smoother: batch Levenberg-Marquardt and ``gtsam.IncrementalFixedLagSmoother``
behind one call, :func:`smooth`, returning the project's :class:`~fgloc.trajectory.Trajectory`.

Robustness: landmark factors carry a Huber / Cauchy kernel (``robust.kernel``); after a batch
solve, detections whose Mahalanobis distance exceeds the chi-square gate are removed and the
graph re-solved (``robust.gate_iterations`` times).  The fixed-lag smoother gates each new
frame's detections before insertion against the initial pose with an inflated covariance
(``fixed_lag.gate_prediction_sigma``) and relies on the kernel afterwards.  ``info`` counts
down-weighted (whitened residual norm > k at the solution) and rejected detections.

Why a Python-driven Levenberg-Marquardt: every factor of this graph is a ``CustomFactor`` (no
built-in GTSAM factor carries O_LA, the time offset, the misalignment or the rolling shutter),
and GTSAM's own optimisers call them from C++ at about ten times the cost of the same call
made by ``graph.linearize`` from Python (``evaluation/bench_smoother_speed.py
--compare-backends`` prints both); the loop below is GTSAM's algorithm step for step, over
GTSAM's own linearisation and linear solver, and a test checks it against
``gtsam.LevenbergMarquardtOptimizer`` (``optimizer.backend: gtsam`` runs that instead).
"""
from __future__ import annotations

import dataclasses
import gc
import time
from collections import deque

import gtsam
import numpy as np
from tqdm import tqdm

from fgloc import plausibility
from fgloc.camera import INTRINSICS
from fgloc.errors import EstimationError
from fgloc.graph import noise as N
from fgloc.graph.build import LandmarkFactor, Problem, build_problem
from fgloc.graph.config import OptimizerConfig, SmootherConfig, load_smoother_config
from fgloc.graph.keys import LATENCY, LENS, MISALIGNMENT, OFFSET, OLA, READOUT, X
from fgloc.frames import so3_log
from fgloc.trajectory import PosePairs, RunInfo, Trajectory


def _whitened_d2(prob: Problem, e, rows=slice(None)) -> np.ndarray:
    """Squared Mahalanobis distances of the landmark residuals ``e`` (all rows of
    :class:`~fgloc.graph.evaluator.LandmarkRows`) at ``rows``."""
    w = np.einsum("mij,mj->mi", prob.landmark_sqrt_info[rows], e[rows])
    return np.sum(w * w, axis=1)


def _d2_all(prob: Problem, values) -> np.ndarray:
    """Squared Mahalanobis distance (m,) of every landmark factor's residual at ``values``,
    in the order of :class:`~fgloc.graph.evaluator.LandmarkRows`."""
    return _whitened_d2(prob, prob.factors.landmark_residuals(values))


def _robust_loss(d2: np.ndarray, kernel: str, k: float) -> np.ndarray:
    """GTSAM's ``mEstimator`` loss of whitened residuals of squared norm ``d2`` (the robust
    factor's error): Cauchy ``k^2 / 2 log(1 + d^2 / k^2)``, Huber ``d^2 / 2`` up to ``k`` and
    ``k |d| - k^2 / 2`` beyond, none ``d^2 / 2``."""
    if kernel == "cauchy":
        return 0.5 * k * k * np.log1p(d2 / (k * k))
    if kernel == "huber":
        d = np.sqrt(d2)
        return np.where(d <= k, 0.5 * d2, k * d - 0.5 * k * k)
    return 0.5 * d2


def graph_error(prob: Problem, others, landmark_rows: np.ndarray):
    """``values -> graph.error(values)`` of the graph made of ``others`` (the factors outside
    the FactorSet: priors, calibration priors) plus every motion factor and the landmark
    factors of ``landmark_rows`` (indices into LandmarkRows), summed from one vectorised
    evaluation of the residuals instead of one Python call per factor (a test checks it
    against GTSAM's own)."""
    kernel, k = prob.robust

    def error(values) -> float:
        ev = prob.factors.evaluate(values, jacobians=False)
        total = sum(f.error(values) for f in others)
        w = np.einsum("nij,nj->ni", prob.attitude_sqrt_info, ev["att"][0])
        total += 0.5 * float(np.sum(w * w))
        if len(prob.velocity_sqrt_info):
            w = np.einsum("nij,nj->ni", prob.velocity_sqrt_info, ev["vel"][0])
            total += 0.5 * float(np.sum(w * w))
        if len(landmark_rows):
            total += float(np.sum(_robust_loss(_whitened_d2(prob, ev["lm"][0], landmark_rows), kernel, k)))
        return float(total)

    return error


class _Prepared:
    """``with _Prepared(prob, values):`` - the factors answer from one vectorised evaluation
    of exactly this ``values`` object (:mod:`fgloc.graph.evaluator`); ``jacobians=False`` for
    an error evaluation."""

    def __init__(self, prob: Problem, values, jacobians: bool = True):
        self.fs, self.values, self.jacobians = prob.factors, values, jacobians

    def __enter__(self):
        self.fs.prepare(self.values, self.jacobians)
        return self

    def __exit__(self, *exc):
        self.fs.release()
        return False


#: ``LevenbergMarquardtParams::minModelFidelity``: GTSAM's default, not exposed to Python (so not
#: configurable for either backend): a step is accepted when the actual cost decrease is more
#: than this share of the decrease the linearised model predicts.
MIN_MODEL_FIDELITY = 1e-3


def lm_params(opt: OptimizerConfig) -> gtsam.LevenbergMarquardtParams:
    """The ``optimizer:`` settings as ``gtsam.LevenbergMarquardtParams`` - one object for both
    backends (GTSAM's own optimiser and :func:`levenberg_marquardt`)."""
    p = gtsam.LevenbergMarquardtParams()
    p.setMaxIterations(opt.max_iterations)
    p.setRelativeErrorTol(opt.relative_error_tol)
    p.setAbsoluteErrorTol(opt.absolute_error_tol)
    p.setlambdaInitial(opt.lambda_initial)
    p.setlambdaFactor(opt.lambda_factor)
    p.setlambdaUpperBound(opt.lambda_upper_bound)
    return p


def levenberg_marquardt(prob: Problem, graph, values, cfg: SmootherConfig, progress: bool = False,
                        stats: dict | None = None, error=None, initial_error: float | None = None):
    """GTSAM's Levenberg-Marquardt (``LevenbergMarquardtOptimizer``, default damping
    ``lambda I``, fixed lambda factor), step for step, driven from Python.

    Each linearisation goes through one vectorised evaluation of the residuals and Jacobians
    (:mod:`fgloc.graph.evaluator`), and each error evaluation through ``error`` (default
    ``graph.error`` over a vectorised evaluation; :func:`graph_error` sums it without calling
    the factors; ``initial_error``: its value at ``values`` when the caller has it) - GTSAM's
    optimiser calls the Python factors one by one from C++, several times slower per call
    (``optimizer.backend: gtsam`` runs it; a test checks both give the same solution).  Per outer iteration: linearise;
    solve the system damped by ``lambda I`` (one prior per variable); accept the step when the
    cost decrease exceeds :data:`MIN_MODEL_FIDELITY` of the linear model's (lambda /= factor,
    floored at the lower bound), else lambda *= factor until the upper bound (give up) or
    until the cost change is below ``relative_error_tol`` of the cost (stop); then
    ``gtsam.checkConvergence`` on the cost before and after.  Returns (values, iterations =
    accepted steps, as ``LevenbergMarquardtOptimizer.iterations()``); ``stats``, when given, is
    filled with ``trials`` (damped solves), ``rejected`` (trials not accepted) and the final
    ``lambda`` (as ``LevenbergMarquardtOptimizer.lambda_()``).
    """
    p = lm_params(cfg.optimizer)
    lam, factor = p.getlambdaInitial(), p.getlambdaFactor()
    lower, upper = p.getlambdaLowerBound(), p.getlambdaUpperBound()
    rel_tol, abs_tol, err_tol = p.getRelativeErrorTol(), p.getAbsoluteErrorTol(), p.getErrorTol()
    dims = values.dims()
    ordering = graph.orderingCOLAMD()
    dampers: dict[float, list] = {}

    def damping(lam):
        if lam not in dampers:
            dampers[lam] = [gtsam.JacobianFactor(k, np.sqrt(lam) * np.eye(d), np.zeros(d),
                                                 gtsam.noiseModel.Unit.Create(d)) for k, d in dims.items()]
        return dampers[lam]

    if error is None:
        def error(v):
            with _Prepared(prob, v, jacobians=False):
                return graph.error(v)

    err = error(values) if initial_error is None else initial_error
    it = trials = 0
    reason = "converged"
    if err <= err_tol:
        if stats is not None:
            stats.update(trials=0, rejected=0, stop=reason, **{"lambda": lam})
        return values, it
    bar = tqdm(total=p.getMaxIterations(), desc="levenberg-marquardt", unit="it", disable=not progress or None,
               leave=False)
    while True:
        current = err
        with _Prepared(prob, values):
            lin = graph.linearize(values)
        while True:                                   # LevenbergMarquardtOptimizer::tryLambda
            damped = gtsam.GaussianFactorGraph()
            damped.push_back(lin)
            for f in damping(lam):
                damped.add(f)
            accepted = stop = False
            trials += 1
            try:
                delta = damped.optimize(ordering)
            except RuntimeError:                      # indeterminant system: more damping
                delta = None
            if delta is not None:
                lin_old = lin.error(gtsam.VectorValues.Zero(delta))
                lin_change = lin_old - lin.error(delta)
                if lin_change >= 0:
                    new = values.retract(delta)
                    new_err = error(new)
                    change = err - new_err
                    if lin_change > np.finfo(float).eps * lin_old:
                        accepted = change / lin_change > MIN_MODEL_FIDELITY
                    stop = abs(change) < rel_tol * err
            if accepted:
                values, err = new, new_err
                lam = max(lower, lam / factor)
                it += 1
                bar.update(1)
                break
            if stop:
                break
            lam *= factor
            if lam >= upper:                          # cannot decrease the cost: give up
                reason = "lambda_upper_bound"
                break
        if reason == "lambda_upper_bound" or not np.isfinite(err):
            reason = reason if np.isfinite(err) else "non_finite_cost"
            break
        if it >= p.getMaxIterations():
            reason = "max_iterations"
            break
        if gtsam.checkConvergence(rel_tol, abs_tol, err_tol, current, err):
            break
    bar.close()
    if stats is not None:
        stats.update(trials=trials, rejected=trials - it, stop=reason, **{"lambda": lam})
    return values, it


def optimise(prob: Problem, graph, values, cfg: SmootherConfig, progress: bool = False, stats: dict | None = None,
             error=None, initial_error: float | None = None):
    """Batch solve with the configured ``optimizer.backend``: ``python``
    (:func:`levenberg_marquardt`, vectorised residuals) or ``gtsam``
    (``gtsam.LevenbergMarquardtOptimizer``, every factor evaluating itself).  Returns
    (values, iterations); ``stats`` gets ``stop``, why the iterations ended."""
    if cfg.optimizer.backend == "python":
        return levenberg_marquardt(prob, graph, values, cfg, progress, stats, error, initial_error)
    opt = gtsam.LevenbergMarquardtOptimizer(graph, values, lm_params(cfg.optimizer))
    try:
        result = opt.optimize()
    except RuntimeError as exc:
        raise EstimationError(f"smoother: gtsam.LevenbergMarquardtOptimizer failed "
                              f"({str(exc).strip().splitlines()[0]})") from None
    if stats is not None:
        stats["stop"] = "max_iterations" if opt.iterations() >= cfg.optimizer.max_iterations else "converged"
    return result, int(opt.iterations())


def _pose_outputs(R, cov6):
    """Position covariance in L (3, 3) and (roll, pitch, yaw) sigma (3,) from a Pose3 marginal
    (tangent [rotation, translation], translation in the body frame)."""
    pos_cov = R @ cov6[3:, 3:] @ R.T
    att = np.sqrt(np.clip(np.diag(N.euler_covariance(R, cov6[:3, :3])), 0, None))
    return pos_cov, att


def _landmark_stats(prob: Problem, d2: np.ndarray, rejected: set, k: float) -> dict:
    """Down-weighted detections (whitened norm above the kernel threshold) and the mean
    normalised innovation (d^2 / dof) over the accepted ones."""
    rows = [(lf.index, lf.dof) for lfs in prob.landmarks for lf in lfs if lf.row not in rejected]
    if not rows:
        return {"down_weighted": 0, "nis_per_dof": float("nan")}
    idx, dof = np.array(rows).T
    return {"down_weighted": int(np.sum(d2[idx] > k * k)), "nis_per_dof": float(np.mean(d2[idx] / dof))}


def _graph(prob: Problem, rejected: set, pinned: dict | None = None):
    """(graph, its error function) without the ``rejected`` detection rows; calibration
    constants' components in ``pinned`` (name -> bool mask) held at their prior means."""
    others = list(prob.priors) + [c.factor((pinned or {}).get(name)) for name, c in prob.constants.items()]
    return graph_with(prob, others, rejected)


def graph_with(prob: Problem, others: list, rejected: set):
    """(graph, its error function) of ``others`` (priors and constants' factors), the motion
    factors and the landmark factors of every detection row not in ``rejected``."""
    g = gtsam.NonlinearFactorGraph()
    for f in others:
        g.add(f)
    for fs in prob.motion:
        for f in fs:
            g.add(f)
    rows = []
    for lfs in prob.landmarks:
        for lf in lfs:
            if lf.row not in rejected:
                g.add(lf.factor)
                rows.append(lf.index)
    return g, graph_error(prob, others, np.asarray(rows, int))


def _solve_gated(prob: Problem, cfg: SmootherConfig, progress: bool, pinned: dict):
    """Levenberg-Marquardt from the problem's initial values, then the chi-square gate and
    re-solves, the ``pinned`` components held.  Returns (values, (graph, its error function),
    rejected rows, iterations, stops)."""
    start = prob.initial
    rejected: set = set()
    graph, error = _graph(prob, rejected, pinned)
    cost0 = error(start)
    if not np.isfinite(cost0):
        raise EstimationError(f"smoother: the cost at the initial values is {cost0} - non-finite numbers in "
                              "the detections or telemetry?")
    # the solves before a gate need not converge as far as the last one: they only decide
    # which detections the gate keeps, and the last solve goes on from where they stopped
    gated = cfg.robust.gate_iterations > 0
    loose = dataclasses.replace(cfg, optimizer=dataclasses.replace(
        cfg.optimizer, relative_error_tol=GATE_SOLVE_TOL_FACTOR * cfg.optimizer.relative_error_tol)) if gated else cfg
    iterations, stops = [], []

    def solve(values, c, initial_error=None):
        stats: dict = {}
        values, iters = optimise(prob, graph, values, c, progress, stats, error, initial_error)
        iterations.append(iters)
        stops.append(stats.get("stop"))
        return values

    values = solve(start, loose, cost0)
    rows = {lf.index: lf for lfs in prob.landmarks for lf in lfs}
    for _ in range(cfg.robust.gate_iterations):
        d2 = _d2_all(prob, values)
        new = {lf.row for i, lf in rows.items() if lf.row not in rejected and d2[i] > prob.gate_chi2[lf.dof]}
        if not new:
            break
        rejected |= new
        graph, error = _graph(prob, rejected, pinned)
        values = solve(values, loose)
    if gated:
        values = solve(values, cfg)
    return values, (graph, error), rejected, iterations, stops


def pose_pair_covariances(prob: Problem, values, marg: gtsam.Marginals, progress: bool = False) -> PosePairs:
    """The joint marginal covariance of every pair of consecutive frames' poses and the
    misalignment (when it is a variable), ``gtsam.Marginals.jointMarginalCovariance``, blocks
    in the order ``[X(k), X(k + 1)(, M)]``; with the velocity factors' sigmas and the solved
    misalignment (:class:`~fgloc.trajectory.PosePairs`)."""
    n = len(prob.t)
    keys = [X(0), X(1)] + ([MISALIGNMENT] if prob.variables.misalignment else [])
    dims = [6, 6] + ([3] if prob.variables.misalignment else [])
    d = sum(dims)
    cov = np.empty((max(n - 1, 0), d, d))
    starts = np.concatenate([[0], np.cumsum(dims)])
    for k in tqdm(range(n - 1), desc="pose pairs", unit="pair", disable=not progress or None, leave=False):
        keys[0], keys[1] = X(k), X(k + 1)
        jm = marg.jointMarginalCovariance(gtsam.KeyVector(keys))
        for i, ki in enumerate(keys):
            for j, kj in enumerate(keys):
                cov[k, starts[i]:starts[i + 1], starts[j]:starts[j + 1]] = jm.at(ki, kj)
    sig = 1.0 / np.diagonal(prob.velocity_sqrt_info, axis1=1, axis2=2) if n > 1 else np.zeros((0, 3))
    m = (gtsam.Rot3.Logmap(values.atRot3(MISALIGNMENT)) if prob.variables.misalignment
         else so3_log(np.asarray(prob.variables.misalignment0, float)))
    return PosePairs(cov=cov, interval_sigma=np.asarray(sig, float), misalignment=np.asarray(m, float))


def _batch(prob: Problem, cfg: SmootherConfig, progress: bool, pairs: bool = False):
    t0 = time.perf_counter()
    pinned = {name: mask.copy() for name, mask in prob.pinned.items()}
    values, (graph, error), rejected, iterations, stops = _solve_gated(prob, cfg, progress, pinned)
    solves = len(iterations)
    marg = _marginals(prob, graph, values)
    more = _unobserved(prob, marg, cfg.calibration.observability, pinned)
    if more:                                   # what the flight cannot see stays at its prior
        for name, mask in more.items():
            pinned[name] = pinned.get(name, np.zeros_like(mask)) | mask
        values = gtsam.Values(values)
        for name, mask in pinned.items():
            prob.constants[name].reset(values, mask)
        graph, error = _graph(prob, rejected, pinned)
        stats = {}
        values, iters = optimise(prob, graph, values, cfg, progress, stats, error)
        solves += 1
        iterations.append(iters)
        stops.append(stats.get("stop"))
        marg = _marginals(prob, graph, values)
    t_solve = time.perf_counter() - t0
    t1 = time.perf_counter()
    final_error = error(values)
    n = len(prob.t)
    pos_cov = np.empty((n, 3, 3))
    att_sig = np.empty((n, 3))
    R_L_B = np.empty((n, 3, 3))
    p_L = np.empty((n, 3))
    for k in tqdm(range(n), desc="covariances", unit="frame", disable=not progress or None, leave=False):
        pose = values.atPose3(X(k))
        R_L_B[k], p_L[k] = pose.rotation().matrix(), pose.translation()
        pos_cov[k], att_sig[k] = _pose_outputs(R_L_B[k], marg.marginalCovariance(X(k)))
    o_la = float(values.atVector(OLA)[0])
    o_sig = float(np.sqrt(marg.marginalCovariance(OLA)[0, 0]))
    info = {"optimizer_backend": cfg.optimizer.backend, "solves": solves, "lm_iterations": iterations,
            "lm_stop": stops, "rejected": len(rejected), "rejected_rows": sorted(int(r) for r in rejected),
            "solve_s": t_solve, "covariance_s": time.perf_counter() - t1, "final_error": final_error}
    info.update(_landmark_stats(prob, _d2_all(prob, values), rejected, prob.info["robust_k"]))
    info["calibration"] = _calibration(prob, values, marg.marginalCovariance, pinned)
    info["calibration_pinned"] = {name: [bool(b) for b in mask] for name, mask in pinned.items()}
    if pairs:
        info["pose_pairs"] = pose_pair_covariances(prob, values, marg, progress)
    return R_L_B, p_L, pos_cov, att_sig, o_la, o_sig, info


def _marginals(prob: Problem, graph, values) -> gtsam.Marginals:
    try:
        with _Prepared(prob, values):
            return gtsam.Marginals(graph, values)
    except RuntimeError as exc:
        raise EstimationError(f"smoother: the solution's covariance is singular "
                              f"({str(exc).strip().splitlines()[0]}); "
                              "is some frame or the landmark alignment unconstrained?") from None


def _unobserved(prob: Problem, marg, ratio: float, pinned: dict) -> dict:
    """name -> bool mask of the calibration components, not pinned yet, whose posterior sigma
    is above ``ratio`` of their prior sigma (the flight did not observe them)."""
    out = {}
    for name, c in prob.constants.items():
        if not c.pinnable:
            continue
        sig = np.sqrt(np.clip(np.diag(marg.marginalCovariance(c.key)), 0, None))
        mask = (sig > ratio * c.sigma) & ~pinned.get(name, np.zeros(len(sig), bool))
        if mask.any():
            out[name] = mask
    return out


def _calibration(prob: Problem, values, marginal, pinned: dict | None = None) -> dict:
    """summary.json ``calibration`` (spec section 5): each estimated constant and its sigma
    (a component held at its prior reports the prior's sigma: the flight did not improve it)."""
    var = prob.variables
    out: dict = {}
    prior_of = {c.key: (c.sigma, (pinned or {}).get(name)) for name, c in prob.constants.items()}

    def sig(key):
        s = np.sqrt(np.clip(np.diag(marginal(key)), 0, None))
        prior, mask = prior_of.get(key, (None, None))
        return s if mask is None else np.where(mask, prior, s)

    if var.offset:
        out["time_offset"] = float(values.atVector(OFFSET)[0])
        out["time_offset_sigma"] = float(sig(OFFSET)[0])
    if var.latency:
        out["velocity_latency"] = float(values.atVector(LATENCY)[0])
        out["velocity_latency_sigma"] = float(sig(LATENCY)[0])
    if var.misalignment:
        out["camera_misalignment"] = [float(v) for v in gtsam.Rot3.Logmap(values.atRot3(MISALIGNMENT))]
        out["camera_misalignment_sigma"] = [float(v) for v in sig(MISALIGNMENT)]
    if var.readout:
        out["readout_time"] = float(values.atVector(READOUT)[0])
        out["readout_time_sigma"] = float(sig(READOUT)[0])
    if var.intrinsics:
        k, k0 = values.atVector(LENS), prob.constants["intrinsics"].mean
        out["intrinsics"] = dict(zip(INTRINSICS, (float(v) for v in k)))
        out["intrinsics_change"] = dict(zip(INTRINSICS, (float(v) for v in k - k0)))
        out["intrinsics_sigma"] = dict(zip(INTRINSICS, (float(v) for v in sig(LENS))))
        out["intrinsics_prior_sigma"] = dict(zip(INTRINSICS, (float(v) for v in prob.constants["intrinsics"].sigma)))
    base = prob.info.get("landmark_prior_offsets") or {}          # priors from a campaign's map
    ybase = prob.info.get("landmark_prior_yaw_offsets") or {}
    if var.landmark_keys:
        out["landmark_offsets"] = {str(i): [float(v) for v in values.atPoint3(key) - prob.initial.atPoint3(key)
                                            + np.asarray(base.get(str(i), np.zeros(3)), float)]
                                   for i, key in var.landmark_keys.items()}
        out["landmark_offsets_sigma"] = {str(i): [float(v) for v in sig(key)]
                                         for i, key in var.landmark_keys.items()}
    if var.yaw_keys:
        out["landmark_yaw_offsets"] = {str(i): float(values.atVector(key)[0] - prob.initial.atVector(key)[0]
                                                     + float(ybase.get(str(i), 0.0)))
                                       for i, key in var.yaw_keys.items()}
        out["landmark_yaw_offsets_sigma"] = {str(i): float(sig(key)[0]) for i, key in var.yaw_keys.items()}
    return out


_LABELS = {"camera_misalignment": (" about camera x", " about camera y", " about camera z"),
           "intrinsics": tuple(f" {name}" for name in INTRINSICS)}


def _calibration_warnings(info: dict) -> list[str]:
    out = []
    for key, what in (("calibration_pinned", "it stays at its prior"),
                      ("calibration_unobserved", "its estimate is no better than its prior")):
        for name, mask in info.get(key, {}).items():
            labels = _LABELS.get(name, ("",))
            for i in np.flatnonzero(mask):
                out.append(f"{name}{labels[i] if i < len(labels) else ''} is not observable in this flight: {what}")
    return out


def _quality_warnings(prob: Problem, info: dict) -> list[str]:
    """The warnings of a solution that may be wrong without failing."""
    out = []
    n_det = max(1, info["detections"])
    share = info["rejected"] / n_det
    if share > REJECTED_SHARE_WARNING:
        cause = ("wrong landmark ids, a moved landmark or a bad camera calibration" if info["calibration_enabled"]
                 else "an undeclared time offset, a misaligned camera, a rolling shutter or a moved landmark "
                      "(calibration is off)")
        out.append(f"{info['rejected']} of {info['detections']} detections ({100 * share:.0f} %) were rejected by "
                   f"the chi-square gate: likely {cause}")
    n_reid = info.get("reidentified_detections", 0)
    if n_reid / n_det > REJECTED_SHARE_WARNING:
        out.append(f"{n_reid} of {info['detections']} detections ({100 * n_reid / n_det:.0f} %) were re-identified: "
                   "each put its landmark at another landmark of the map and took that one's id (misread id "
                   "circles? check the print, the lighting and the detector's id threshold)")
    nis = info.get("nis_per_dof", float("nan"))
    lo, hi = NIS_PER_DOF_BAND
    if np.isfinite(nis) and not lo <= nis <= hi:
        out.append(f"landmark innovations are inconsistent: mean NIS per dof {nis:.2f} (about 1 expected): "
                   + ("the measurement noise (camera.yaml pixel_sigma) is too small for these detections "
                      "or an error source is not modelled" if nis > hi else
                      "the measurement noise (camera.yaml pixel_sigma) is larger than these detections need"))
    if any(s in ("lambda_upper_bound", "non_finite_cost") for s in info.get("lm_stop", [])):
        out.append("Levenberg-Marquardt stopped without converging (damping at its upper bound): "
                   "the solution may not be the optimum")
    return out


def _plausibility_warnings(flight, prob: Problem, info: dict, p_L: np.ndarray) -> list[str]:
    """The flight's own implausibilities (:func:`fgloc.plausibility.flight_warnings`), every
    calibrated constant against its prior and the altitude against the vertical velocity
    integral (:mod:`fgloc.plausibility`): a user's mistake is named, never a silent answer."""
    priors = {name: (c.mean, c.sigma) for name, c in prob.constants.items()}
    values = dict(info.get("calibration", {}))
    if not info.get("o_la_held_sigma") and np.isfinite(info.get("o_la_prior_sigma", np.nan)) \
            and info.get("init_o_la_source", "none") != "none":
        priors["landmark_alignment_angle"] = (np.array([info["init_o_la"]]), np.array([info["o_la_prior_sigma"]]))
        values["landmark_alignment_angle"] = info["o_la"]
    out = plausibility.flight_warnings(flight)
    out += plausibility.prior_warnings(values, priors)
    offset = float(values.get("time_offset", flight.meta.time_offset))
    out += plausibility.altitude_warnings(prob.t, p_L[:, 2], flight.telemetry, offset)
    return out


#: The solves before a chi-square gate stop at this multiple of ``relative_error_tol``.
GATE_SOLVE_TOL_FACTOR = 10.0
#: A larger share of gated detections is warned about (fraction).
REJECTED_SHARE_WARNING = 0.05
#: Mean NIS per degree of freedom outside this band is warned about.
NIS_PER_DOF_BAND = (0.3, 3.0)


def _fixed_lag(prob: Problem, cfg: SmootherConfig, lag: float, progress: bool):
    fl = cfg.fixed_lag
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(fl.relinearize_threshold)
    params.relinearizeSkip = fl.relinearize_skip
    params.setFactorization("QR")
    smoother = gtsam.IncrementalFixedLagSmoother(lag, params)
    n = len(prob.t)
    R_L_B = np.empty((n, 3, 3))
    p_L = np.empty((n, 3))
    pos_cov = np.empty((n, 3, 3))
    att_sig = np.empty((n, 3))
    done = np.zeros(n, bool)
    window: deque[int] = deque()
    rejected: set = set()
    update_s = np.zeros(n)
    frame_s = np.zeros(n)
    fallbacks = [0]
    lm_rows = prob.factors.lm
    # a rolling-shutter factor needs its neighbour frames' poses: frame k's detections go in
    # with frame k + delay, its last neighbour
    delay = int(np.max(lm_rows.n - lm_rows.k[:, None], initial=0)) if lm_rows.rolling_shutter else 0
    last_taken = [float(prob.t[0]) if len(prob.t) else 0.0]      # dead-reckoned from the first frame
    globals_ = [k for k in (OLA, OFFSET, LATENCY, MISALIGNMENT, READOUT, LENS) if prob.initial.exists(k)]
    globals_ += list(prob.landmark_keys.values()) + list(prob.variables.yaw_keys.values())

    def marginal(key):
        try:
            return smoother.marginalCovariance(key)
        except RuntimeError:   # iSAM2's Bayes tree can be near-singular: recompute from its factors
            fallbacks[0] += 1
            graph = gtsam.NonlinearFactorGraph()
            for i in range(smoother.getFactors().size()):
                f = smoother.getFactors().at(i)
                if f is not None:
                    graph.add(f)
            try:
                return gtsam.Marginals(graph, smoother.calculateEstimate()).marginalCovariance(key)
            except RuntimeError as exc:
                raise EstimationError(f"fixed-lag smoother: covariance of {gtsam.DefaultKeyFormatter(key)} "
                                      f"is singular ({str(exc).strip().splitlines()[0]})") from None

    constants_at = [None] * n                # the calibration each frame was recorded with

    def record(k):
        pose = smoother.calculateEstimatePose3(X(k))
        R_L_B[k], p_L[k] = pose.rotation().matrix(), pose.translation()
        pos_cov[k], att_sig[k] = _pose_outputs(R_L_B[k], marginal(X(k)))
        snap = gtsam.Values()
        for key in globals_:
            _initial(smoother, key, snap)
        constants_at[k] = snap
        done[k] = True

    for k in tqdm(range(n), desc="fixed-lag", unit="frame", disable=not progress or None, leave=False):
        t_frame = time.perf_counter()
        tk = float(prob.t[k])
        while window and prob.t[window[0]] < tk - lag:   # leaves the window in this update
            record(window.popleft())
        factors = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        stamps = {}
        pose0 = prob.initial.atPose3(X(k)) if k == 0 else _predict(smoother, prob, k)
        values.insert(X(k), pose0)
        stamps[X(k)] = tk
        if k == 0:
            for f in prob.priors:
                factors.add(f)
            for name, c in prob.constants.items():
                factors.add(c.factor(prob.pinned.get(name)))
            for key in globals_:
                values.insert(_initial(prob.initial, key))
            sig = fl.first_pose_sigma
            factors.add(gtsam.PriorFactorPose3(X(0), pose0, gtsam.noiseModel.Isotropic.Sigma(6, sig)))
        for key in globals_:                             # keep O_LA and the calibration alive
            stamps[key] = tk
        for f in prob.motion[k]:
            factors.add(f)
        ready = k - delay
        if ready >= 0:
            # the prediction's uncertainty grows with the time dead-reckoned since a detection was last taken
            drift = float(prob.t[ready] - last_taken[0])
            if _add_landmarks(prob, ready, smoother, values, factors, rejected, cfg, first=k == 0, drift=drift):
                last_taken[0] = float(prob.t[ready])
        t0 = time.perf_counter()
        try:
            smoother.update(factors, values, stamps)
        except RuntimeError as exc:
            raise EstimationError(f"fixed-lag smoother failed at frame {int(prob.frame[k])} "
                                  f"(t = {tk:.3f} s): {exc}") from None
        update_s[k] = time.perf_counter() - t0
        window.append(k)
        frame_s[k] = time.perf_counter() - t_frame
    for ready in range(max(n - delay, 0), n):              # the last frames' detections
        factors = gtsam.NonlinearFactorGraph()
        _add_landmarks(prob, ready, smoother, gtsam.Values(), factors, rejected, cfg, first=False)
        if factors.size():
            try:
                smoother.update(factors, gtsam.Values(), {})
            except RuntimeError as exc:
                raise EstimationError(f"fixed-lag smoother failed at the last frames: {exc}") from None
    for k in window:
        record(k)
    assert done.all(), "fixed-lag: a frame was never recorded"
    est = smoother.calculateEstimate()
    o_la = float(est.atVector(OLA)[0])
    o_sig = float(np.sqrt(marginal(OLA)[0, 0]))
    info = {"rejected": len(rejected), "rejected_rows": sorted(int(r) for r in rejected), "lag_s": lag,
            "marginal_fallbacks": fallbacks[0],
            "update_ms_p50": float(np.percentile(update_s, 50) * 1e3),
            "update_ms_p95": float(np.percentile(update_s, 95) * 1e3),
            "frame_ms_p95": float(np.percentile(frame_s, 95) * 1e3),
            "update_s": update_s.tolist(), "frame_s": frame_s.tolist(), "solve_s": float(update_s.sum())}
    info.update(_landmark_stats(prob, _d2_recorded(prob, R_L_B, p_L, constants_at), rejected,
                                prob.info["robust_k"]))
    info["calibration"] = _calibration(prob, est, marginal)
    ratio = cfg.calibration.observability                  # reported; the fixed-lag smoother cannot re-solve
    info["calibration_pinned"] = {}
    unseen = {name: np.sqrt(np.clip(np.diag(marginal(c.key)), 0, None)) > ratio * c.sigma
              for name, c in prob.constants.items() if c.pinnable}
    info["calibration_unobserved"] = {name: [bool(b) for b in m] for name, m in unseen.items() if m.any()}
    return R_L_B, p_L, pos_cov, att_sig, o_la, o_sig, info


def _d2_recorded(prob: Problem, R_L_B, p_L, constants_at) -> np.ndarray:
    """Squared Mahalanobis distance (m,) of every landmark factor's residual at the fixed-lag
    outputs: each frame's detections at the poses as recorded and the calibration its frame
    was recorded with (a constant carried as a variable moves while the window runs)."""
    d2 = np.zeros(len(prob.landmark_sqrt_info))
    lm = prob.factors.lm
    for lfs in prob.landmarks:
        for lf in lfs:
            v = gtsam.Values(constants_at[lf.frame_pos])
            for j in {int(lm.k[lf.index]), *(int(x) for x in lm.n[lf.index])}:
                v.insert(X(j), gtsam.Pose3(gtsam.Rot3(R_L_B[j]), p_L[j]))
            e, _ = prob.factors.landmark_row(v, lf.index)
            w = prob.landmark_sqrt_info[lf.index] @ e[0]
            d2[lf.index] = float(w @ w)
    return d2


def _add_landmarks(prob: Problem, k: int, smoother, new_values, factors, rejected: set, cfg, first: bool,
                   drift: float = 0.0) -> bool:
    """Gate frame k's detections at the current estimate (with ``new_values`` not yet in the
    smoother; ``drift`` s dead-reckoned since a detection was last taken) and add those that
    pass to ``factors``.  Returns whether any was taken."""
    if not prob.landmarks[k]:
        return False
    current = gtsam.Values() if first else gtsam.Values(smoother.calculateEstimate())
    current.insert(new_values)
    taken = False
    for lf in prob.landmarks[k]:
        if _gate_before_insert(lf, prob, current, cfg, drift):
            factors.add(lf.factor)
            taken = True
        else:
            rejected.add(lf.row)
    return taken


def _kind(key) -> str:
    """The GTSAM type of one of the smoother's variables."""
    c = gtsam.Symbol(key).chr()
    return "Pose3" if c == ord("x") else "Rot3" if key == MISALIGNMENT else "Point3" if c == ord("l") else "Vector"


def _initial(values, key, out=None):
    """A copy of one variable of ``values`` (a ``gtsam.Values``, or a fixed-lag smoother's
    current estimate) into ``out`` (default a new one-entry Values insertable elsewhere)."""
    out = gtsam.Values() if out is None else out
    getter = ("at" if isinstance(values, gtsam.Values) else "calculateEstimate") + _kind(key)
    out.insert(key, getattr(values, getter)(key))
    return out


def _predict(smoother, prob: Problem, k: int) -> gtsam.Pose3:
    """The new frame's start pose: its initial rotation, the previous estimate moved by the
    initial values' displacement (keeps the start consistent with what is already solved)."""
    prev = smoother.calculateEstimatePose3(X(k - 1))
    a, b = prob.initial.atPose3(X(k - 1)), prob.initial.atPose3(X(k))
    return gtsam.Pose3(b.rotation(), prev.translation() + (b.translation() - a.translation()))


def _gate_before_insert(lf: LandmarkFactor, prob: Problem, values, cfg: SmootherConfig, drift: float = 0.0) -> bool:
    """Chi-square test of a new detection at the current estimate, the measurement covariance
    inflated by the uncertainty of its frame's predicted pose (``gate_prediction_rotation_sigma``
    rad; ``gate_prediction_sigma`` m, grown by the telemetry velocity's sigma over ``drift``
    seconds of dead reckoning; linearised with the factor's own Jacobian)."""
    if cfg.robust.gate_iterations == 0:
        return True
    e, J = prob.factors.landmark_row(values, lf.index)
    S = prob.landmark_sqrt_info[lf.index]
    ew = S @ e[0]
    Hw = S @ J.pose[0]                                             # [rotation, translation]
    fl = cfg.fixed_lag
    pos = fl.gate_prediction_sigma ** 2 + (max(cfg.motion.velocity_sigma) * drift) ** 2   # velocity error, eq. 4.17
    P = np.diag([fl.gate_prediction_rotation_sigma ** 2] * 3 + [pos] * 3)
    S = np.eye(len(ew)) + Hw @ P @ Hw.T
    return float(ew @ np.linalg.solve(S, ew)) <= prob.gate_chi2[lf.dof]


def smooth(flight, config: SmootherConfig | None = None, mode: str = "batch", lag: float | None = None,
           progress: bool = True, calibration: dict | None = None, pose_pairs: bool = False,
           priors: dict | None = None) -> Trajectory:
    """Estimate the flight's trajectory with the factor-graph smoother.

    Parameters
    ----------
    flight : fgloc.flight.Flight
    config : SmootherConfig, default the bundled ``configs/smoother.yaml``
    mode : ``"batch"`` (Levenberg-Marquardt over the whole flight) or ``"fixed-lag"``
        (``gtsam.IncrementalFixedLagSmoother``; each frame's output is its estimate when it
        leaves the window of ``lag`` seconds, default ``fixed_lag.lag``)
    progress : show tqdm bars on stderr
    calibration : summary.json ``calibration`` of an earlier run to start from (time offset,
        latency, misalignment, readout, landmarks) instead of searching; the fixed-lag
        smoother holds those constants at its values, and without it (calibration on) runs
        the batch smoother first to find them
    pose_pairs : batch only: also the joint covariance of each pair of consecutive poses
        (``Trajectory.pose_pairs``, :func:`pose_pair_covariances`; what a pose between
        frames needs, e.g. ``fgloc source``)
    priors : a campaign's posterior (``fgloc campaign``'s summary.json ``calibration``): the
        lens, readout and landmarks start from it with its sigmas as their priors (batch)

    Returns
    -------
    Trajectory with estimator ``"smoother-batch"`` or ``"smoother-fixed-lag"``, one row per
    camera frame inside the telemetry span; ``info`` holds the counts, timings,
    ``calibration`` (spec section 5) and ``warnings`` (one-line strings).

    Raises
    ------
    EstimationError
        bad ``mode`` / ``lag``; no landmark ever seen; non-finite telemetry or detections; a
        telemetry gap over ``motion.max_gap`` (policy ``error``); a singular solution (see
        :func:`fgloc.graph.build.build_problem` for the documented, counted cases instead).
    """
    if mode not in ("batch", "fixed-lag"):
        raise EstimationError(f"smooth: mode must be 'batch' or 'fixed-lag', got {mode!r}")
    cfg = config if config is not None else load_smoother_config()
    lag = float(cfg.fixed_lag.lag if lag is None else lag)
    if mode == "fixed-lag" and not (np.isfinite(lag) and lag > 0):
        raise EstimationError(f"smooth: the fixed-lag window must be a positive number of seconds, got {lag}")
    t_all = time.perf_counter()
    calibrated_by = "given" if calibration is not None else None
    if mode == "fixed-lag" and calibration is None and cfg.calibration.enabled:
        # the window cannot calibrate a flight (see build_problem): the batch smoother does, first
        batch = smooth(flight, cfg, "batch", progress=progress)
        calibration = dict(batch.info["calibration"], landmark_alignment_angle=batch.o_la,
                           landmark_alignment_sigma=batch.o_la_sigma,
                           calibration_pinned=batch.info["calibration_pinned"])
        calibrated_by = "batch"
    # The graph holds tens of thousands of small Python objects (factor closures); the cyclic
    # garbage collector re-traversing them costs a large share of the run.  Reference counting
    # still frees everything; cycles wait until the collector is switched back on at the end.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        prob = build_problem(flight, cfg, mode, progress, start=calibration, prior_from=priors)
        if mode == "batch":
            R, p, pos_cov, att_sig, o_la, o_sig, extra = _batch(prob, cfg, progress, pose_pairs)
        else:
            R, p, pos_cov, att_sig, o_la, o_sig, extra = _fixed_lag(prob, cfg, lag, progress)
    except EstimationError as exc:
        # a failure that follows from an implausible input names that input, not only the symptom
        found = plausibility.flight_warnings(flight)
        if found:
            raise EstimationError(f"{exc}; likely cause: {found[0]}") from None
        raise
    finally:
        if gc_was_enabled:
            gc.enable()
    info = dict(prob.info)
    pairs = extra.pop("pose_pairs", None)
    info.update(extra)
    if prob.info.get("o_la_held_sigma"):                    # held at an earlier run's O_LA
        o_sig = prob.info["o_la_held_sigma"]
    info["o_la"], info["o_la_sigma"] = o_la, o_sig
    if calibrated_by:
        info["calibration_held_from"] = calibrated_by
    if not prob.variables.offset:
        info["calibration"].setdefault("time_offset", prob.variables.offset0)
    info["warnings"] = (prob.warnings + _calibration_warnings(info)
                        + _quality_warnings(prob, info) + _plausibility_warnings(flight, prob, info, p))
    info["total_s"] = time.perf_counter() - t_all
    lv = np.array([len(lfs) for lfs in prob.landmarks], int)
    return Trajectory(t=prob.t.copy(), p_L=p, R_L_B=R, position_cov=pos_cov, attitude_sigma=att_sig,
                      o_la=o_la, o_la_sigma=o_sig, landmarks_in_view=lv,
                      estimator="smoother-batch" if mode == "batch" else "smoother-fixed-lag",
                      info=RunInfo.from_mapping(info),     # the shared keys typed, the smoother's own in extras
                      pose_pairs=pairs)
