"""The factor-graph smoother: batch Levenberg-Marquardt and ``gtsam.IncrementalFixedLagSmoother``
behind one call, :func:`smooth`, returning the project's :class:`~fgloc.trajectory.Trajectory`.

Robustness: landmark factors carry a Huber / Cauchy kernel (``robust.kernel``); after a batch
solve, detections whose Mahalanobis distance exceeds the chi-square gate are removed and the
graph re-solved (``robust.gate_iterations`` times).  The fixed-lag smoother gates each new
frame's detections before insertion against the initial pose with an inflated covariance
(``fixed_lag.gate_prediction_sigma``) and relies on the kernel afterwards.  ``info`` counts
down-weighted (whitened residual norm > k at the solution) and rejected detections.
"""
from __future__ import annotations

import gc
import time
from collections import deque

import gtsam
import numpy as np
from tqdm import tqdm

from fgloc.errors import EstimationError
from fgloc.graph import factors as F
from fgloc.graph import noise as N
from fgloc.graph.build import LandmarkFactor, Problem, build_problem
from fgloc.graph.config import OptimizerConfig, SmootherConfig, load_smoother_config
from fgloc.graph.keys import OFFSET, OLA, X
from fgloc.trajectory import Trajectory


def _d2(lf: LandmarkFactor, values) -> float:
    e = lf.sqrt_info @ lf.factor.unwhitenedError(values)
    return float(e @ e)


class _Prepared:
    """``with _Prepared(prob, values):`` - the factors answer from one vectorised evaluation."""

    def __init__(self, prob: Problem, values):
        self.ev, self.values = prob.evaluator, values

    def __enter__(self):
        if self.ev is not None:
            self.ev.prepare(self.values)
        return self

    def __exit__(self, *exc):
        if self.ev is not None:
            self.ev.release()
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
                        stats: dict | None = None):
    """GTSAM's Levenberg-Marquardt (``LevenbergMarquardtOptimizer``, default damping
    ``lambda I``, fixed lambda factor), step for step, driven from Python.

    Each linearisation and error evaluation goes through the vectorised residuals
    (:mod:`fgloc.graph.vectorised`) - GTSAM's optimiser calls Python factors one by one from
    its worker threads, where they contend for the interpreter lock (``optimizer.backend:
    gtsam`` runs it; a test checks both give the same solution).  Per outer iteration: linearise;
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

    def error(v):
        with _Prepared(prob, v):
            return graph.error(v)

    err = error(values)
    it = trials = 0
    if err <= err_tol:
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
                break
        if it >= p.getMaxIterations() or gtsam.checkConvergence(rel_tol, abs_tol, err_tol, current, err) \
                or not np.isfinite(err):
            break
    bar.close()
    if stats is not None:
        stats.update(trials=trials, rejected=trials - it, **{"lambda": lam})
    return values, it


def optimise(prob: Problem, graph, values, cfg: SmootherConfig, progress: bool = False):
    """Batch solve with the configured ``optimizer.backend``: ``python``
    (:func:`levenberg_marquardt`, vectorised residuals) or ``gtsam``
    (``gtsam.LevenbergMarquardtOptimizer``, every factor evaluating itself).  Returns
    (values, iterations)."""
    if cfg.optimizer.backend == "python":
        return levenberg_marquardt(prob, graph, values, cfg, progress)
    opt = gtsam.LevenbergMarquardtOptimizer(graph, values, lm_params(cfg.optimizer))
    try:
        result = opt.optimize()
    except RuntimeError as exc:
        raise EstimationError(f"smoother: gtsam.LevenbergMarquardtOptimizer failed "
                              f"({str(exc).strip().splitlines()[0]})") from None
    return result, int(opt.iterations())


def _pose_outputs(R, cov6):
    """Position covariance in L (3, 3) and (roll, pitch, yaw) sigma (3,) from a Pose3 marginal
    (tangent [rotation, translation], translation in the body frame)."""
    pos_cov = R @ cov6[3:, 3:] @ R.T
    att = np.sqrt(np.clip(np.diag(N.euler_covariance(R, cov6[:3, :3])), 0, None))
    return pos_cov, att


def _landmark_stats(prob: Problem, values, rejected: set, k: float) -> dict:
    with _Prepared(prob, values):
        return _landmark_stats_at(prob, values, rejected, k)


def _landmark_stats_at(prob: Problem, values, rejected: set, k: float) -> dict:
    down = 0
    for lfs in prob.landmarks:
        for lf in lfs:
            if lf.row not in rejected and _d2(lf, values) > k * k:
                down += 1
    return {"down_weighted": down}


def _landmark_offsets(prob: Problem, values, marginals_fn) -> dict:
    out = {}
    for lid, key in prob.landmark_keys.items():
        est = values.atPoint3(key)
        nominal = prob.initial.atPoint3(key)
        cov = marginals_fn(key)
        out[str(lid)] = {"offset": [float(v) for v in est - nominal],
                         "sigma": [float(v) for v in np.sqrt(np.diag(cov))]}
    return out


def _graph(prob: Problem, rejected: set) -> gtsam.NonlinearFactorGraph:
    g = gtsam.NonlinearFactorGraph()
    for f in prob.priors:
        g.add(f)
    for fs in prob.motion:
        for f in fs:
            g.add(f)
    for lfs in prob.landmarks:
        for lf in lfs:
            if lf.row not in rejected:
                g.add(lf.factor)
    return g


def _batch(prob: Problem, cfg: SmootherConfig, progress: bool):
    t0 = time.perf_counter()
    rejected: set = set()
    graph = _graph(prob, rejected)
    with _Prepared(prob, prob.initial):
        cost0 = graph.error(prob.initial)
    if not np.isfinite(cost0):
        raise EstimationError(f"smoother: the cost at the initial values is {cost0} - non-finite numbers in "
                              "the detections or telemetry?")
    values, iters = optimise(prob, graph, prob.initial, cfg, progress)
    solves, iterations = 1, [iters]
    for _ in range(cfg.robust.gate_iterations):
        with _Prepared(prob, values):
            new = {lf.row for lfs in prob.landmarks for lf in lfs
                   if lf.row not in rejected and _d2(lf, values) > prob.gate_chi2[lf.dof]}
        if not new:
            break
        rejected |= new
        graph = _graph(prob, rejected)
        values, iters = optimise(prob, graph, values, cfg, progress)
        solves += 1
        iterations.append(iters)
    t_solve = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        with _Prepared(prob, values):
            marg = gtsam.Marginals(graph, values)
    except RuntimeError as exc:
        raise EstimationError(f"smoother: the solution's covariance is singular ({exc}); "
                              "is some frame or the landmark alignment unconstrained?") from None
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
    with _Prepared(prob, values):
        final_error = float(graph.error(values))
    info = {"optimizer_backend": cfg.optimizer.backend, "solves": solves, "lm_iterations": iterations,
            "rejected": len(rejected),
            "rejected_rows": sorted(int(r) for r in rejected),
            "solve_s": t_solve, "covariance_s": time.perf_counter() - t1,
            "final_error": final_error}
    info.update(_landmark_stats(prob, values, rejected, prob.info["robust_k"]))
    if prob.estimate_offset:
        info["time_offset"] = float(values.atVector(OFFSET)[0])
        info["time_offset_sigma"] = float(np.sqrt(marg.marginalCovariance(OFFSET)[0, 0]))
    if prob.landmark_keys:
        info["landmark_offsets"] = _landmark_offsets(prob, values, marg.marginalCovariance)
    return R_L_B, p_L, pos_cov, att_sig, o_la, o_sig, info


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

    def record(k):
        pose = smoother.calculateEstimatePose3(X(k))
        R_L_B[k], p_L[k] = pose.rotation().matrix(), pose.translation()
        pos_cov[k], att_sig[k] = _pose_outputs(R_L_B[k], marginal(X(k)))
        done[k] = True

    for k in tqdm(range(n), desc="fixed-lag", unit="frame", disable=not progress or None, leave=False):
        t_frame = time.perf_counter()
        tk = float(prob.t[k])
        while window and prob.t[window[0]] < tk - lag:   # leaves the window in this update
            record(window.popleft())
        factors = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        stamps = {}
        pose0 = prob.initial.atPose3(X(k))
        values.insert(X(k), pose0)
        stamps[X(k)] = tk
        if k == 0:
            for f in prob.priors:
                factors.add(f)
            values.insert(OLA, prob.initial.atVector(OLA))
            for key in prob.landmark_keys.values():
                values.insert(key, prob.initial.atPoint3(key))
            sig = fl.first_pose_sigma
            factors.add(gtsam.PriorFactorPose3(X(0), pose0, gtsam.noiseModel.Isotropic.Sigma(6, sig)))
        stamps[OLA] = tk                                 # keep O_LA (and landmarks) alive
        for key in prob.landmark_keys.values():
            stamps[key] = tk
        for f in prob.motion[k]:
            factors.add(f)
        for lf in prob.landmarks[k]:
            if _gate_before_insert(lf, prob, values, cfg):
                factors.add(lf.factor)
            else:
                rejected.add(lf.row)
        t0 = time.perf_counter()
        try:
            smoother.update(factors, values, stamps)
        except RuntimeError as exc:
            raise EstimationError(f"fixed-lag smoother failed at frame {int(prob.frame[k])} "
                                  f"(t = {tk:.3f} s): {exc}") from None
        update_s[k] = time.perf_counter() - t0
        window.append(k)
        frame_s[k] = time.perf_counter() - t_frame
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
    merged = gtsam.Values(est)
    for k in range(n):                                    # outputs as recorded when marginalised
        pose = gtsam.Pose3(gtsam.Rot3(R_L_B[k]), p_L[k])
        if merged.exists(X(k)):
            merged.update(X(k), pose)
        else:
            merged.insert(X(k), pose)
    info.update(_landmark_stats(prob, merged, rejected, prob.info["robust_k"]))
    if prob.landmark_keys:
        info["landmark_offsets"] = _landmark_offsets(prob, est, marginal)
    return R_L_B, p_L, pos_cov, att_sig, o_la, o_sig, info


#: metres; forward-difference step of the fixed-lag gate's position Jacobian (corner factors)
_GATE_STEP = 1e-6


def _gate_before_insert(lf: LandmarkFactor, prob: Problem, values, cfg: SmootherConfig) -> bool:
    """Chi-square test of a new detection at the frame's initial pose, the measurement
    covariance inflated by ``gate_prediction_sigma`` of position uncertainty (linearised)."""
    if cfg.robust.gate_iterations == 0:
        return True
    pose = values.atPose3(X(lf.frame_pos))
    if lf.z_rae is not None and not prob.landmark_keys:          # RAE: analytic Jacobian
        e, Hp, _ = F.rae_error(pose.rotation().matrix(), pose.translation(), lf.p_landmark_L, lf.z_rae)
        H = Hp[:, 3:]
    else:                                                        # generic: forward differences
        v = gtsam.Values(values)
        if not v.exists(OLA):
            v.insert(OLA, prob.initial.atVector(OLA))
        for key in prob.landmark_keys.values():
            if not v.exists(key):
                v.insert(key, prob.initial.atPoint3(key))
        e = lf.factor.unwhitenedError(v)
        H = np.empty((len(e), 3))
        for j in range(3):
            d = np.zeros(6)
            d[3 + j] = _GATE_STEP
            vp = gtsam.Values(v)
            vp.update(X(lf.frame_pos), pose.retract(d))
            H[:, j] = (lf.factor.unwhitenedError(vp) - e) / _GATE_STEP
    info = lf.sqrt_info.T @ lf.sqrt_info
    S = np.linalg.inv(info) + cfg.fixed_lag.gate_prediction_sigma ** 2 * H @ H.T
    return float(e @ np.linalg.solve(S, e)) <= prob.gate_chi2[lf.dof]


def smooth(flight, config: SmootherConfig | None = None, mode: str = "batch", lag: float | None = None,
           progress: bool = True) -> Trajectory:
    """Estimate the flight's trajectory with the factor-graph smoother.

    Parameters
    ----------
    flight : fgloc.flight.Flight
    config : SmootherConfig, default the bundled ``configs/smoother.yaml``
    mode : ``"batch"`` (Levenberg-Marquardt over the whole flight) or ``"fixed-lag"``
        (``gtsam.IncrementalFixedLagSmoother``; each frame's output is its estimate when it
        leaves the window of ``lag`` seconds, default ``fixed_lag.lag``)
    progress : show tqdm bars on stderr

    Returns
    -------
    Trajectory with estimator ``"smoother-batch"`` or ``"smoother-fixed-lag"``, one row per
    camera frame inside the telemetry span; ``info`` holds the counts and timings.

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
    # The graph holds tens of thousands of small Python objects (factor closures); the cyclic
    # garbage collector re-traversing them costs ~40 % of the run.  Reference counting still
    # frees everything; cycles wait until the collector is switched back on at the end.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        prob = build_problem(flight, cfg, mode, progress)
        if mode == "batch":
            R, p, pos_cov, att_sig, o_la, o_sig, extra = _batch(prob, cfg, progress)
        else:
            R, p, pos_cov, att_sig, o_la, o_sig, extra = _fixed_lag(prob, cfg, lag, progress)
    finally:
        if gc_was_enabled:
            gc.enable()
    info = dict(prob.info)
    info.update(extra)
    info["o_la"], info["o_la_sigma"] = o_la, o_sig
    info["time_offset_estimated"] = prob.estimate_offset
    if not prob.estimate_offset:
        info["time_offset"] = prob.time_offset0
    info["total_s"] = time.perf_counter() - t_all
    lv = np.array([len(lfs) for lfs in prob.landmarks], int)
    return Trajectory(t=prob.t.copy(), p_L=p, R_L_B=R, position_cov=pos_cov, attitude_sigma=att_sig,
                      o_la=o_la, o_la_sigma=o_sig, landmarks_in_view=lv,
                      estimator="smoother-batch" if mode == "batch" else "smoother-fixed-lag", info=info)
