"""What a sweep worker executes: simulate one flight, run each estimator on it and score it
against the simulator's ground truth (one results row per estimator).

:func:`run_job` takes and returns plain data (a :class:`~fgloc.sweep.spec.Job`, a list of
dicts), so it runs the same in-process, in a local process pool or on a Dask worker.  Every
value in a row except the ``runtime_s`` / ``sim_runtime_s`` columns is a deterministic
function of the job.
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from fgloc.errors import FglocError

#: Row columns with the run's figures (all metres / degrees / plain numbers; None if failed).
METRICS = ("rmse_x", "rmse_y", "rmse_z", "rmse_3d", "mae_x", "mae_y", "mae_z", "bias_x", "bias_y", "bias_z",
           "rmse_3d_all", "max_3d", "orientation_deg_mean", "orientation_deg_rmse", "yaw_deg_mae", "pitch_deg_mae",
           "roll_deg_mae", "nees_mean", "nees_mean_all", "o_la_error_deg", "frames", "frames_with_landmarks")

#: Columns that measure time (wall and CPU seconds): the only ones that may differ between two
#: executions of the same run.
TIMING_COLUMNS = ("runtime_s", "sim_runtime_s", "cpu_s", "sim_cpu_s")

#: What each metric means, for tables and plot axes: (label, unit, display scale).
METRIC_INFO: dict[str, tuple[str, str, float]] = {
    "rmse_x": ("X RMSE", "cm", 100.0), "rmse_y": ("Y RMSE", "cm", 100.0), "rmse_z": ("Z RMSE", "cm", 100.0),
    "rmse_3d": ("3-D position RMSE", "cm", 100.0),
    "mae_x": ("X mean |error|", "cm", 100.0), "mae_y": ("Y mean |error|", "cm", 100.0),
    "mae_z": ("Z mean |error|", "cm", 100.0),
    "bias_x": ("X mean error", "cm", 100.0), "bias_y": ("Y mean error", "cm", 100.0),
    "bias_z": ("Z mean error", "cm", 100.0),
    "rmse_3d_all": ("3-D position RMSE, all frames", "cm", 100.0), "max_3d": ("max 3-D position error", "cm", 100.0),
    "orientation_deg_mean": ("mean orientation error", "deg", 1.0),
    "orientation_deg_rmse": ("orientation error RMSE", "deg", 1.0),
    "yaw_deg_mae": ("yaw mean |error|", "deg", 1.0), "pitch_deg_mae": ("pitch mean |error|", "deg", 1.0),
    "roll_deg_mae": ("roll mean |error|", "deg", 1.0),
    "nees_mean": ("position NEES (3 dof)", "", 1.0), "nees_mean_all": ("position NEES, all frames", "", 1.0),
    "o_la_error_deg": ("|O_LA error|", "deg", 1.0),
    "frames": ("frames", "", 1.0), "frames_with_landmarks": ("frames with landmarks", "", 1.0),
    "runtime_s": ("estimator runtime", "s", 1.0),
}

#: Failures of one run that become a row with ``status: failed`` instead of stopping the sweep:
#: user-level errors (e.g. never three landmarks in view) and numerical breakdowns of a
#: diverging estimator (a non-positive-definite covariance, an indeterminant graph).
RUN_FAILURES = (FglocError, np.linalg.LinAlgError, RuntimeError)


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def score(trajectory, groundtruth, o_la_true: float, max_dt: float | None = None) -> dict[str, Any]:
    """The row's figures for ``trajectory`` against the simulator's ground truth.

    ``max_dt``: time-association tolerance, seconds (default ``flight_max_dt`` of
    ``configs/evaluation.yaml``, as the report and Table 6.2 use).

    Position errors are in L (metres) over the frames with landmarks in view (the thesis's
    rule, Tables 6.2 / 7.1) unless the name says ``_all``; orientation errors are the angle
    of ``R_true^T R_est`` (degrees) and the Z-Y-X Euler errors; NEES is the position NEES
    with the estimator's marginal covariance (chi-square with 3 dof when consistent).
    """
    from fgloc.evaluation.metrics import error_stats, evaluate_trajectory, mean_absolute_error, rmse
    from fgloc.frames import quat_to_matrix, wrap_angle

    if max_dt is None:
        from fgloc.evaluation.settings import load_evaluation_config
        max_dt = load_evaluation_config().flight_max_dt
    R_ref = None if groundtruth.q_L_B is None else quat_to_matrix(groundtruth.q_L_B)
    ev = evaluate_trajectory(trajectory, groundtruth.t, groundtruth.p_L, R_ref, max_dt=max_dt)
    vis = ev.with_landmarks
    out: dict[str, Any] = {m: None for m in METRICS}
    out["frames"] = int(len(trajectory))
    out["frames_with_landmarks"] = int(np.sum(np.asarray(trajectory.landmarks_in_view) > 0))
    out["o_la_error_deg"] = _f(abs(math.degrees(float(wrap_angle(trajectory.o_la - o_la_true)))))
    if len(ev.err):
        out["rmse_3d_all"] = _f(error_stats(np.linalg.norm(ev.err, axis=1)).rmse)
        q_all = ev.nees[np.isfinite(ev.nees)]
        out["nees_mean_all"] = _f(q_all.mean()) if len(q_all) else None
    if not vis.any():
        return out
    r, mae, bias = rmse(ev.err, vis), mean_absolute_error(ev.err, vis), ev.err[vis].mean(axis=0)
    for i, ax in enumerate("xyz"):
        out[f"rmse_{ax}"], out[f"mae_{ax}"], out[f"bias_{ax}"] = _f(r[i]), _f(mae[i]), _f(bias[i])
    d = error_stats(np.linalg.norm(ev.err[vis], axis=1))
    out["rmse_3d"], out["max_3d"] = _f(d.rmse), _f(d.max)
    q = ev.nees[vis]
    q = q[np.isfinite(q)]
    out["nees_mean"] = _f(q.mean()) if len(q) else None
    if ev.orientation_err_deg is not None:
        a = error_stats(np.asarray(ev.orientation_err_deg)[vis])
        out["orientation_deg_mean"], out["orientation_deg_rmse"] = _f(a.mean), _f(a.rmse)
    if ev.euler_err_deg is not None:
        m = mean_absolute_error(ev.euler_err_deg, vis)                     # roll, pitch, yaw
        out["roll_deg_mae"], out["pitch_deg_mae"], out["yaw_deg_mae"] = (_f(v) for v in m)
    return out


def _estimate(flight, run):
    from fgloc.config import from_mapping
    if run.estimator == "ukf":
        from ukf_baseline import UkfConfig, run_ukf
        return run_ukf(flight, from_mapping(UkfConfig, run.estimator_config, "ukf"), progress=False)
    from fgloc.graph import SmootherConfig, smooth
    mode = "batch" if run.estimator == "smoother-batch" else "fixed-lag"
    return smooth(flight, from_mapping(SmootherConfig, run.estimator_config, "smoother"), mode=mode, progress=False)


def run_job(job) -> list[dict[str, Any]]:
    """Simulate ``job``'s flight and run each of its estimators; one row (dict) per run.

    A row: ``key, estimator, replicate, seed, params`` (the swept values), ``status``
    (``ok`` / ``failed``), ``error`` (the failure's message or None), the :data:`METRICS`,
    ``runtime_s`` / ``cpu_s`` (estimator wall / CPU seconds) and ``sim_runtime_s`` /
    ``sim_cpu_s`` (the flight's simulation, shared by the job's rows): :data:`TIMING_COLUMNS`.
    """
    from fgloc.sim import sim_config_from_mapping, simulate

    t0, c0 = time.perf_counter(), time.process_time()
    sim_cfg = sim_config_from_mapping(job.simulation, "sweep job simulation")
    result = simulate(sim_cfg, seed=job.seed)
    sim_s, sim_cpu = time.perf_counter() - t0, time.process_time() - c0
    rows = []
    for run in job.runs:
        row: dict[str, Any] = {"key": run.key, "estimator": run.estimator, "replicate": run.replicate,
                               "seed": run.seed, "params": dict(run.cell), "status": "ok", "error": None}
        t1, c1 = time.perf_counter(), time.process_time()
        try:
            traj = _estimate(result.flight, run)
            figures = score(traj, result.flight.groundtruth, result.truth.o_la)
        except RUN_FAILURES as exc:
            row["status"] = "failed"
            row["error"] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"[:300]
            figures = {m: None for m in METRICS}
        row.update(figures)
        row["runtime_s"] = time.perf_counter() - t1
        row["cpu_s"] = time.process_time() - c1
        row["sim_runtime_s"] = sim_s
        row["sim_cpu_s"] = sim_cpu
        rows.append(row)
    return rows
