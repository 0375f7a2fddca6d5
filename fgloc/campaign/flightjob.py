"""One flight of a campaign as a worker's job: its graph linearised at the current shared
values, its own variables eliminated onto the shared ones (a Schur complement), and their step
given a shared step (back-substitution).

The flight's graph is the batch smoother's (:func:`fgloc.graph.build.build_problem`, its keys
in the flight's namespace, :class:`fgloc.graph.keys.GraphKeys`) without the priors of the
shared variables (the landmarks of its site; the lens and readout of its drone), which the
coordinator holds once for the whole campaign; the detections its solo solve gated out stay
out and the calibration components that solve could not observe stay pinned.

At a linearisation point the job linearises the graph (``graph.linearize``: whitened Jacobians
and residuals, GTSAM's robust reweighting), eliminates the local variables with
``eliminatePartialSequential`` (an ordering of the local keys, COLAMD with the shared keys
constrained last) and reads the remaining factors' information ``(H, eta)`` over the shared
keys: the linearised cost minimised over the local step is ``q(ds) = 1/2 ds' H ds - ds' eta
+ c``.  The local step is affine in the shared step, ``dl = k + K ds``, from the Bayes net's
back-substitution (``optimize(given)``), so the next point needs no Bayes net in memory.
Each point's result is a file (``CACHE/<flight>/<point>.npz``, written atomically): a job
whose file exists returns it without linearising.
"""
from __future__ import annotations

import gc
import hashlib
import io
from dataclasses import dataclass, field
from pathlib import Path

import gtsam
import numpy as np

from fgloc.atomic import write_bytes
from fgloc.graph.build import build_problem
from fgloc.graph.config import SmootherConfig
from fgloc.graph.keys import GraphKeys
from fgloc.graph.smoother import _Prepared, graph_with

#: Calibration constants of a drone (shared by its flights); the others stay per flight.
DRONE_CONSTANTS = ("intrinsics", "readout_time")


@dataclass(frozen=True)
class FlightSpec:
    """What a worker needs to rebuild one flight's graph: its folder, the smoother config,
    its keys, and from its solo solve the start (``start``: name -> array, see
    :func:`local_values`), the rejected detection rows and the pinned calibration masks."""

    name: str
    folder: str
    config: SmootherConfig
    keys: GraphKeys
    start: dict
    rejected: tuple[int, ...] = ()
    pinned: dict = field(default_factory=dict)
    cache: str = ""
    mount_mean_sigma: float | None = None


@dataclass
class FlightModel:
    """A flight's graph in a worker's memory."""

    prob: object
    graph: gtsam.NonlinearFactorGraph
    error: object
    local_keys: list[int]
    shared_keys: list[int]
    shared_priors: dict          # key -> (mean (d,), sigma (d,))
    start: gtsam.Values


_MODELS: dict[tuple, FlightModel] = {}
#: Flight graphs a worker keeps built (the oldest is dropped beyond this).
MAX_MODELS = 64


def model_of(spec: FlightSpec) -> FlightModel:
    """The flight's graph, built once per worker process."""
    tag = (spec.name, spec.folder, spec.keys, repr(spec.config), repr(spec.start.get("o_la")))
    m = _MODELS.get(tag)
    if m is None:
        if len(_MODELS) >= MAX_MODELS:
            _MODELS.pop(next(iter(_MODELS)))
        m = _MODELS[tag] = build_model(spec)
    return m


def build_model(spec: FlightSpec) -> FlightModel:
    from fgloc.flight import read_flight

    flight = read_flight(spec.folder)
    was = gc.isenabled()
    gc.disable()
    try:
        prob = build_problem(flight, spec.config, "batch", progress=False, keys=spec.keys)
    finally:
        if was:
            gc.enable()
    ks = spec.keys
    var = prob.variables
    shared = [ks.lens] if var.intrinsics else []
    shared += [ks.readout] if var.readout else []
    shared += sorted(var.landmark_keys.values()) + sorted(var.yaw_keys.values())
    shared_set = set(shared)
    priors: dict = {}
    others = []
    for f in prob.priors:
        fkeys = list(f.keys())
        if len(fkeys) == 1 and fkeys[0] in shared_set:
            priors[fkeys[0]] = (np.asarray(_prior_mean(f), float), np.asarray(f.noiseModel().sigmas(), float))
        else:
            others.append(f)
    for name, c in prob.constants.items():
        if name in DRONE_CONSTANTS:
            priors[c.key] = (np.asarray(c.mean, float), np.asarray(c.sigma, float))
        else:
            mask = spec.pinned.get(name)
            others.append(c.factor(None if mask is None else np.asarray(mask, bool)))
    if spec.mount_mean_sigma is not None and var.misalignment:
        # the flight's misalignment about the drone's mount mean (shared, a rotation vector)
        others.append(mount_mean_factor(ks.misalignment, ks.mount_mean, spec.mount_mean_sigma))
        shared.append(ks.mount_mean)
        shared_set.add(ks.mount_mean)
        c = prob.constants["camera_misalignment"]
        priors[ks.mount_mean] = (np.zeros(3), np.asarray(c.sigma, float))
    g, error = graph_with(prob, others, set(spec.rejected))
    local = [k for k in prob.initial.keys() if k not in shared_set]
    start = local_values(prob, spec)
    return FlightModel(prob, g, error, sorted(local), shared, priors, start)


def mount_mean_error(mu, R_m):
    """``e = Log(Exp(mu)^T M)`` (3,) and its Jacobians in M (right perturbation, ``Jr^-1(e)``)
    and in the rotation vector mu (``-Jr^-1(e) R_e^T Jr(mu)``)."""
    from fgloc.frames import so3_exp, so3_log, so3_right_jacobian, so3_right_jacobian_inv
    R_e = so3_exp(mu).T @ R_m
    e = so3_log(R_e)
    Jinv = so3_right_jacobian_inv(e)
    return e, Jinv, -Jinv @ R_e.T @ so3_right_jacobian(mu)


def mount_mean_factor(m_key: int, mu_key: int, sigma: float):
    """A flight's misalignment ``M`` (Rot3) about the drone's mean mount ``mu`` (a 3-vector)."""
    def error_func(this, values, H):
        e, Hm, Hmu = mount_mean_error(np.asarray(values.atPoint3(mu_key), float), values.atRot3(m_key).matrix())
        if H is not None:
            H[0], H[1] = Hm, Hmu
        return e

    return gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(3, sigma), [m_key, mu_key], error_func)


def _prior_mean(f):
    """The mean of a GTSAM prior factor (PriorFactorPoint3 / PriorFactorVector)."""
    return np.ravel(f.prior())


def local_values(prob, spec: FlightSpec) -> gtsam.Values:
    """The flight's own variables at its solo solution (``spec.start``: ``R_L_B`` (n, 3, 3),
    ``p_L`` (n, 3), ``o_la``, and ``time_offset``, ``velocity_latency``,
    ``camera_misalignment`` where they are variables)."""
    ks, var, st = spec.keys, prob.variables, spec.start
    n = len(prob.t)
    R, p = np.asarray(st["R_L_B"], float), np.asarray(st["p_L"], float)
    if len(R) != n:
        raise ValueError(f"{spec.folder}: the solo solve estimated {len(R)} frames, the campaign's graph {n}")
    v = gtsam.Values()
    for k in range(n):
        v.insert(ks.pose(k), gtsam.Pose3(gtsam.Rot3(R[k]), p[k]))
    v.insert(ks.ola, np.array([float(st["o_la"])]))
    if var.offset:
        v.insert(ks.offset, np.array([float(st["time_offset"])]))
    if var.latency:
        v.insert(ks.latency, np.array([float(st["velocity_latency"])]))
    if var.misalignment:
        v.insert(ks.misalignment, gtsam.Rot3.Expmap(np.asarray(st["camera_misalignment"], float)))
    return v


# --------------------------------------------------------------------------- values <-> arrays
def values_to_arrays(values: gtsam.Values, keys) -> dict:
    """``values`` at ``keys`` as arrays (npz-able): poses (n, 12), rotations (n, 9), vectors."""
    out = {}
    for key in keys:
        sym = gtsam.Symbol(key)
        name = f"{chr(sym.chr())}{sym.index()}"
        c = chr(sym.chr())
        if c == "x":
            P = values.atPose3(key)
            out[name] = np.concatenate([P.rotation().matrix().ravel(), P.translation()])
        elif c == "m":
            out[name] = values.atRot3(key).matrix().ravel()
        else:
            out[name] = np.asarray(values.atVector(key), float)
    return out


def arrays_to_values(arrays: dict, keys) -> gtsam.Values:
    v = gtsam.Values()
    for key in keys:
        sym = gtsam.Symbol(key)
        a = arrays[f"{chr(sym.chr())}{sym.index()}"]
        c = chr(sym.chr())
        if c == "x":
            v.insert(key, gtsam.Pose3(gtsam.Rot3(a[:9].reshape(3, 3)), a[9:]))
        elif c == "m":
            v.insert(key, gtsam.Rot3(a.reshape(3, 3)))
        elif c == "l":
            v.insert(key, np.asarray(a, float))           # Point3
        else:
            v.insert(key, np.asarray(a, float))
    return v


def insert_shared(values: gtsam.Values, shared: dict) -> None:
    """Add the shared variables (key -> vector; landmarks are Point3, the rest vectors)."""
    for key, x in shared.items():
        values.insert(int(key), np.asarray(x, float))


def point_key(parent: str | None, shared: dict, salt: str = "") -> str:
    """The name of a linearisation point: a hash of its parent point's name and the shared
    values (every flight's local values follow from them)."""
    h = hashlib.sha1()
    h.update((parent or "start").encode())
    h.update(salt.encode())
    for key in sorted(shared):
        h.update(int(key).to_bytes(8, "little"))
        h.update(np.ascontiguousarray(shared[key], float).tobytes())
    return h.hexdigest()[:20]


# --------------------------------------------------------------------------- the job
def linearise(model: FlightModel, values: gtsam.Values) -> dict:
    """Cost, reduced information and back-substitution of the flight at ``values``."""
    prob, graph = model.prob, model.graph
    with _Prepared(prob, values):
        lin = graph.linearize(values)
    dims = values.dims()
    shared = [k for k in model.shared_keys]
    ordering_all = gtsam.Ordering.ColamdConstrainedLastGaussianFactorGraph(lin, shared)
    local_set = set(model.local_keys)
    ordering = gtsam.Ordering()
    for i in range(ordering_all.size()):
        if ordering_all.at(i) in local_set:
            ordering.push_back(ordering_all.at(i))
    zero = gtsam.VectorValues()
    for k in list(model.local_keys) + shared:
        zero.insert(k, np.zeros(dims[k]))
    e0 = float(lin.error(zero))
    bayes, remaining = lin.eliminatePartialSequential(ordering)
    sdims = [int(dims[k]) for k in shared]
    offs = np.concatenate([[0], np.cumsum(sdims)]).astype(int)
    ds = int(offs[-1])
    present = set(remaining.keyVector()) if remaining.size() else set()
    idx = [i for i, k in enumerate(shared) if k in present]
    H = np.zeros((ds, ds))
    eta = np.zeros(ds)
    if idx:
        ordr = gtsam.Ordering()
        for i in idx:
            ordr.push_back(shared[i])
        Hs, es = remaining.hessian(ordr)
        cols = np.concatenate([np.arange(offs[i], offs[i + 1]) for i in idx])
        H[np.ix_(cols, cols)] = Hs
        eta[cols] = np.ravel(es)
    zs = gtsam.VectorValues()
    for i, k in enumerate(shared):
        zs.insert(k, np.zeros(sdims[i]))
    c = float(remaining.error(zs)) if remaining.size() else 0.0
    # dl = k0 + K ds: the back-substitution at ds = 0 and at each unit shared direction
    ldims = [int(dims[k]) for k in model.local_keys]
    loffs = np.concatenate([[0], np.cumsum(ldims)]).astype(int)

    def flat(vv):
        return np.concatenate([vv.at(k) for k in model.local_keys]) if model.local_keys else np.zeros(0)

    k0 = flat(bayes.optimize(zs))
    K = np.zeros((int(loffs[-1]), ds))
    for j in range(ds):
        i = int(np.searchsorted(offs, j, side="right") - 1)
        unit = gtsam.VectorValues()
        for q, key in enumerate(shared):
            e = np.zeros(sdims[q])
            if q == i:
                e[j - offs[i]] = 1.0
            unit.insert(key, e)
        K[:, j] = flat(bayes.optimize(unit)) - k0
    return {"H": H, "eta": eta, "c": c, "e0": e0, "k0": k0, "K": K}


def retract_local(model: FlightModel, values: gtsam.Values, dl: np.ndarray) -> gtsam.Values:
    dims = values.dims()
    vv = gtsam.VectorValues()
    o = 0
    for k in model.local_keys:
        d = int(dims[k])
        vv.insert(k, dl[o:o + d])
        o += d
    local = gtsam.Values()
    for k in model.local_keys:
        _copy(values, k, local)
    return local.retract(vv)


def _copy(values, key, out):
    c = chr(gtsam.Symbol(key).chr())
    if c == "x":
        out.insert(key, values.atPose3(key))
    elif c == "m":
        out.insert(key, values.atRot3(key))
    else:
        out.insert(key, values.atVector(key))


def cache_file(spec: FlightSpec, point: str) -> Path:
    return Path(spec.cache) / spec.name / f"{point}.npz"


def load_point(spec: FlightSpec, point: str) -> dict | None:
    path = cache_file(spec, point)
    if not path.exists():
        return None
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def flight_job(spec: FlightSpec, point: str, parent: str | None, shared: dict, step: np.ndarray | None) -> dict:
    """Linearise the flight at a point and eliminate its own variables (see module doc).

    ``point``: the point's name; ``parent``: the point it steps from (None: the solo start);
    ``shared``: key -> value of this flight's shared variables at the point; ``step``: the
    shared step from ``parent`` (this flight's shared keys in order).  Returns the cost and
    ``(H, eta, c, e0)``; ``computed``: False when the point's file already held it."""
    got = load_point(spec, point)
    if got is not None:
        return _summary(got, computed=False)
    model = model_of(spec)
    if parent is None:
        local = model.start
    else:
        prev = load_point(spec, parent)
        if prev is None:
            raise RuntimeError(f"{spec.name}: linearisation point {parent} is missing from the cache")
        before = arrays_to_values(_local_arrays(prev), model.local_keys)
        dl = prev["k0"] + prev["K"] @ np.asarray(step, float)
        local = retract_local(model, before, dl)
    values = gtsam.Values(local)
    insert_shared(values, {k: shared[k] for k in model.shared_keys})
    was = gc.isenabled()
    gc.disable()
    try:
        cost = float(model.error(values))
        res = linearise(model, values) if np.isfinite(cost) else None
    finally:
        if was:
            gc.enable()
    arrays = {f"local_{k}": v for k, v in values_to_arrays(local, model.local_keys).items()}
    if res is None:
        n_s = sum(int(np.size(shared[k])) for k in model.shared_keys)
        res = {"H": np.zeros((n_s, n_s)), "eta": np.zeros(n_s), "c": 0.0, "e0": 0.0,
               "k0": np.zeros(0), "K": np.zeros((0, n_s))}
    out = dict(arrays, cost=np.array(cost), H=res["H"], eta=res["eta"], c=np.array(res["c"]),
               e0=np.array(res["e0"]), k0=res["k0"], K=res["K"])
    buf = io.BytesIO()
    np.savez(buf, **out)
    path = cache_file(spec, point)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes(path, buf.getvalue())
    return _summary(out, computed=True)


def _local_arrays(saved: dict) -> dict:
    return {k[len("local_"):]: v for k, v in saved.items() if k.startswith("local_")}


def _summary(saved: dict, computed: bool) -> dict:
    return {"cost": float(saved["cost"]), "H": np.asarray(saved["H"]), "eta": np.asarray(saved["eta"]),
            "c": float(saved["c"]), "e0": float(saved["e0"]), "computed": computed}


def setup_job(spec: FlightSpec) -> dict:
    """The flight's shared keys and their priors (key -> mean, sigma), its local dimension."""
    m = model_of(spec)
    return {"shared_keys": list(m.shared_keys), "priors": m.shared_priors,
            "local_dim": int(sum(m.start.dims()[k] for k in m.local_keys))}


def rest_factors(keys: list[int], dims: list[int], H: np.ndarray) -> list:
    """GTSAM factors carrying the information ``H`` (over ``keys`` of ``dims``) that the rest
    of the campaign holds on this flight's shared variables: one HessianFactor per key
    (its diagonal block) and per pair (the off-diagonal block), zero information vector
    (only covariances are read from them)."""
    offs = np.concatenate([[0], np.cumsum(dims)]).astype(int)
    out = []
    for i, ki in enumerate(keys):
        si = slice(offs[i], offs[i + 1])
        out.append(gtsam.HessianFactor(ki, H[si, si], np.zeros(dims[i]), 0.0))
        for j in range(i + 1, len(keys)):
            sj = slice(offs[j], offs[j + 1])
            if np.any(H[si, sj]):
                out.append(gtsam.HessianFactor(ki, keys[j], np.zeros((dims[i], dims[i])), H[si, sj],
                                               np.zeros(dims[i]), np.zeros((dims[j], dims[j])),
                                               np.zeros(dims[j]), 0.0))
    return out


def output_job(spec: FlightSpec, point: str, shared: dict, H_rest: np.ndarray, out_dir: str,
               extra: dict | None = None) -> dict:
    """Write the flight's campaign outputs (spec section 4, in ``out_dir``): its poses at the
    campaign's solution, their covariances from the joint posterior (its own graph linearised
    there plus ``H_rest``, the information the rest of the campaign and the priors hold on its
    shared variables) and its own calibration with sigmas.  Returns its accuracy figures."""
    from fgloc.flight import read_flight
    from fgloc.graph.smoother import _pose_outputs
    from fgloc.runs import write_run
    from fgloc.trajectory import Trajectory

    model = model_of(spec)
    saved = load_point(spec, point)
    local = arrays_to_values(_local_arrays(saved), model.local_keys)
    values = gtsam.Values(local)
    insert_shared(values, {k: shared[k] for k in model.shared_keys})
    prob, ks = model.prob, spec.keys
    with _Prepared(prob, values):
        lin = model.graph.linearize(values)
    dims = values.dims()
    gfg = gtsam.GaussianFactorGraph()
    gfg.push_back(lin)
    for f in rest_factors(model.shared_keys, [int(dims[k]) for k in model.shared_keys], H_rest):
        gfg.push_back(f)
    zero = gtsam.VectorValues()
    for k in values.keys():
        zero.insert(k, np.zeros(dims[k]))
    marg = gtsam.Marginals(gfg, zero)
    n = len(prob.t)
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    pos_cov = np.empty((n, 3, 3))
    att = np.empty((n, 3))
    for k in range(n):
        pose = values.atPose3(ks.pose(k))
        R[k], p[k] = pose.rotation().matrix(), pose.translation()
        pos_cov[k], att[k] = _pose_outputs(R[k], marg.marginalCovariance(ks.pose(k)))
    var = prob.variables

    def sig(key, name):
        s = np.sqrt(np.clip(np.diag(marg.marginalCovariance(key)), 0, None))
        mask = spec.pinned.get(name)
        c = prob.constants.get(name)
        return np.where(np.asarray(mask, bool), c.sigma, s) if mask is not None and c is not None else s

    cal = {}
    if var.offset:
        cal["time_offset"] = float(values.atVector(ks.offset)[0])
        cal["time_offset_sigma"] = float(sig(ks.offset, "time_offset")[0])
    if var.latency:
        cal["velocity_latency"] = float(values.atVector(ks.latency)[0])
        cal["velocity_latency_sigma"] = float(sig(ks.latency, "velocity_latency")[0])
    if var.misalignment:
        cal["camera_misalignment"] = [float(v) for v in gtsam.Rot3.Logmap(values.atRot3(ks.misalignment))]
        cal["camera_misalignment_sigma"] = [float(v) for v in sig(ks.misalignment, "camera_misalignment")]
    cal.update((extra or {}).get("shared_calibration", {}))
    info = dict(prob.info)
    info.update({"calibration": cal, "campaign": (extra or {}).get("campaign"),
                 "final_error": float(saved["cost"]), "warnings": list(prob.warnings)})
    lv = np.array([len(lfs) for lfs in prob.landmarks], int)
    o_la = float(values.atVector(ks.ola)[0])
    tr = Trajectory(t=prob.t.copy(), p_L=p, R_L_B=R, position_cov=pos_cov, attitude_sigma=att, o_la=o_la,
                    o_la_sigma=float(np.sqrt(marg.marginalCovariance(ks.ola)[0, 0])), landmarks_in_view=lv,
                    estimator="smoother-campaign", info=info)
    flight = read_flight(spec.folder)
    write_run(flight, tr, out_dir)
    return {"position_rmse": position_rmse(tr, flight), "calibration": cal, "o_la": o_la, "o_la_sigma": tr.o_la_sigma,
            "nees": _nees(tr, flight), "frames": len(tr), "frames_with_landmarks": int(np.sum(lv > 0))}


def _errors_with_landmarks(tr, flight):
    """(position errors (n, 3) m against groundtruth.csv, the frames' mask) over the frames with
    landmarks in view; None without a ground truth or such a frame."""
    gt = flight.groundtruth
    if gt is None:
        return None
    idx = np.searchsorted(gt.t, tr.t)
    ok = (idx < len(gt.t)) & (np.asarray(tr.landmarks_in_view) > 0)
    ok[ok] &= np.abs(gt.t[idx[ok]] - tr.t[ok]) < 1e-6
    if not ok.any():
        return None
    return tr.p_L[ok] - gt.p_L[idx[ok]], ok


def position_rmse(tr, flight) -> float | None:
    """3-D position RMSE (m) against groundtruth.csv over the frames with landmarks in view."""
    e = _errors_with_landmarks(tr, flight)
    return None if e is None else float(np.sqrt(np.mean(np.sum(e[0] ** 2, axis=1))))


def _nees(tr, flight) -> float | None:
    """Mean position NEES (3 dof) against groundtruth.csv over the frames with landmarks."""
    e = _errors_with_landmarks(tr, flight)
    if e is None:
        return None
    d, ok = e
    return float(np.mean(np.einsum("ni,nij,nj->n", d, np.linalg.inv(tr.position_cov[ok]), d)))
