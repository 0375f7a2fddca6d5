"""The thesis's accuracy table (Table 6.2): mean absolute X/Y/Z error (cm, over the steps with
landmarks in view) and yaw/pitch/roll error (degrees), beside the thesis's own figures.

Thin on purpose: association and errors come from :mod:`fgloc.evaluation.metrics`
(:func:`~fgloc.evaluation.metrics.evaluate_associated`, the figures the report shows too).
Only numpy (and the project's JSON converter, :func:`fgloc.flight.outputs.json_safe`) here.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from fgloc.evaluation.metrics import associate, evaluate_associated, format_headline, headline, share_inside_3sigma
from fgloc.flight.outputs import json_safe
from fgloc.frames import quat_to_matrix

#: Thesis Table 6.2 (simulation mean position and orientation errors).
THESIS_TABLE_6_2: dict[str, float] = {"x_cm": 2.1, "y_cm": 4.6, "z_cm": 5.0,
                                      "yaw_deg": 0.15, "pitch_deg": 0.23, "roll_deg": 0.19}
#: Thesis Table 7.1 (flight tests against an RTK receiver): mean absolute error per L axis (cm),
#: mean standard deviation (cm) and the expected orientation error (degrees).
THESIS_TABLE_7_1: dict[str, float] = {"x_cm": 6.0, "y_cm": 6.5, "z_cm": 7.8, "sd_x_cm": 7.0, "sd_y_cm": 13.0,
                                      "sd_z_cm": 15.0, "yaw_deg": 0.15, "pitch_deg": 0.23, "roll_deg": 0.19}
COLUMNS = (("x_cm", "X-error", "cm"), ("y_cm", "Y-error", "cm"), ("z_cm", "Z-error", "cm"),
           ("yaw_deg", "Yaw error", "deg"), ("pitch_deg", "Pitch error", "deg"), ("roll_deg", "Roll error", "deg"))


def accuracy(trajectory, groundtruth, max_dt: float | None = None) -> dict[str, Any]:
    """Table 6.2 figures of one trajectory against a ground truth.

    Parameters
    ----------
    trajectory : fgloc.trajectory.Trajectory
    groundtruth : fgloc.flight.GroundTruth
        Body origin in L (and optionally R_L_B as quaternions); interpolated at the estimate
        times (each within ``max_dt`` seconds of both bracketing reference samples).
    max_dt : float, seconds, or None for ``flight_max_dt`` of the bundled
        ``configs/evaluation.yaml`` (the tolerance the report uses too)

    Returns
    -------
    dict with ``x_cm, y_cm, z_cm`` (mean |error| per L axis, centimetres) and ``yaw_deg,
    pitch_deg, roll_deg`` (mean |Euler error| of R_L_B, degrees; NaN without ground-truth
    attitude), all over the frames with landmarks in view (the thesis's rule), plus
    ``frames_evaluated``, ``frames_with_landmarks_evaluated`` and
    ``share_inside_3sigma_xyz`` (share of those frames whose error is within 3 sigma) and
    ``headline`` (:func:`~fgloc.evaluation.metrics.headline`: the 3-D RMSE over the frames
    with landmarks in view, and over all frames).
    Plain floats, ready for JSON (NaN becomes ``None``).
    """
    if max_dt is None:
        from fgloc.evaluation.settings import load_evaluation_config
        max_dt = load_evaluation_config().flight_max_dt
    i_ref, i_est = associate(groundtruth.t, trajectory.t, max_dt=max_dt, interpolate=True)
    nan = float("nan")
    out: dict[str, Any] = {k: nan for k, _, _ in COLUMNS}
    out.update(frames_evaluated=int(len(i_est)), frames_with_landmarks_evaluated=0,
               share_inside_3sigma_xyz=[nan, nan, nan], headline=headline(np.zeros(0), np.zeros(0, bool)))
    if len(i_est) == 0:
        return json_safe(out)
    R_ref = None if groundtruth.q_L_B is None else quat_to_matrix(groundtruth.q_L_B)
    ev = evaluate_associated(trajectory, i_ref, i_est, groundtruth.p_L, R_ref)   # the report's figures
    vis = ev.with_landmarks
    out["frames_with_landmarks_evaluated"] = int(vis.sum())
    out["headline"] = ev.summary["headline"]
    if not vis.any():
        return json_safe(out)
    s = ev.summary
    out["x_cm"], out["y_cm"], out["z_cm"] = (100.0 * v for v in s["mae_xyz_with_landmarks"])
    out["share_inside_3sigma_xyz"] = [float(v) for v in share_inside_3sigma(ev.err, ev.sigma, mask=vis)]
    if R_ref is not None:
        out["roll_deg"], out["pitch_deg"], out["yaw_deg"] = s["mae_rpy_deg_with_landmarks"]
    return json_safe(out)


def format_table(results: Mapping[str, Mapping[str, Any]],
                 reference: Mapping[str, float] | None = THESIS_TABLE_6_2,
                 reference_name: str = "thesis Table 6.2") -> str:
    """Table 6.2 as text: one row per estimator (``results[name]`` from :func:`accuracy`),
    the thesis's figures first."""
    rows = []
    if reference is not None:
        rows.append((reference_name, reference))
    rows.extend(results.items())
    name_w = max([len("estimator")] + [len(n) for n, _ in rows])
    head = f"{'estimator':<{name_w}}  " + "  ".join(f"{label:>11}" for _, label, _ in COLUMNS)
    lines = [head, "-" * len(head)]
    for name, r in rows:
        cells = []
        for key, _, unit in COLUMNS:
            v = r.get(key)
            if v is None or not math.isfinite(float(v)):
                cells.append(f"{'n/a':>11}")
            elif unit == "cm":
                cells.append(f"{float(v):8.3f} cm")
            else:
                cells.append(f"{float(v):7.3f} deg")
        lines.append(f"{name:<{name_w}}  " + "  ".join(cells))
    lines.append("position: mean |error| per L axis over frames with landmarks in view; "
                 "attitude: mean |Z-Y-X Euler error| of R_L_B")
    for name, r in results.items():
        if isinstance(r.get("headline"), Mapping):
            lines.append(f"{name}: {format_headline(r['headline'])}")
    return "\n".join(lines)
