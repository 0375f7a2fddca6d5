"""What an estimator writes (spec section 4): trajectory.tum, trajectory.csv and summary.json,
read back too; TUM trajectories of other tools; and the project-wide JSON converter."""
from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from fgloc.atomic import write_text
from fgloc.fileio import MAX_JSON_BYTES
from fgloc.flight.csvio import _check_unit, _csv_text, _floats_cells, _ints_cells, _read_csv
from fgloc.flight.textio import _NUMBER, _err, _read_text, _show, _split_lines
from fgloc.frames import euler_zyx_to_matrix
from fgloc.trajectory import RunInfo, Trajectory

#: trajectory.csv (spec section 4): the required head, then the columns fgloc adds.
TRAJECTORY_COLUMNS = ("t", "x", "y", "z", "roll", "pitch", "yaw", "sigma_x", "sigma_y", "sigma_z")
TRAJECTORY_EXTRA_COLUMNS = ("sigma_roll", "sigma_pitch", "sigma_yaw", "landmarks_in_view")
SUMMARY_KEYS = ("estimator", "landmark_alignment_angle", "landmark_alignment_sigma", "frames",
                "frames_with_landmarks")
TUM_QUAT_NORM_TOL = 1e-2    # trajectory.tum written by other tools, often with 4 decimals


def json_safe(value):
    """``value`` as plain JSON data: numpy arrays and scalars to Python, NaN and inf to None,
    paths to str, mappings' keys to str.  Every JSON the project writes goes through it
    (summary.json, fgloc.runs, fgloc.evaluation.table / report, the CLI's ``--json``)."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, Path):
        return str(value)
    return value


def write_estimator_outputs(trajectory: Trajectory, out_dir, summary: dict | None = None) -> Path:
    """Write spec section 4's outputs into ``out_dir`` (created), each atomically.

    ``trajectory.tum`` (``t x y z qx qy qz qw``), ``trajectory.csv`` (the spec's columns, then
    ``sigma_roll,sigma_pitch,sigma_yaw,landmarks_in_view``; NaN sigmas as ``nan``) and
    ``summary.json``: the required keys from ``trajectory``, then ``trajectory.info``
    (:meth:`~fgloc.trajectory.RunInfo.as_summary`), then
    ``summary`` (later ones win); non-finite numbers become ``null``.  Returns ``out_dir``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tr = trajectory
    q = tr.quaternions if len(tr) else np.zeros((0, 4))
    rpy = tr.rpy if len(tr) else np.zeros((0, 3))
    sig = tr.position_sigma
    cols_tum = [_floats_cells(tr.t)] + [_floats_cells(tr.p_L[:, i]) for i in range(3)] + \
               [_floats_cells(q[:, i]) for i in range(4)]
    write_text(out / "trajectory.tum", "".join(" ".join(r) + "\n" for r in zip(*cols_tum)))
    cols = [_floats_cells(tr.t)] + [_floats_cells(tr.p_L[:, i]) for i in range(3)]
    cols += [_floats_cells(rpy[:, i]) for i in range(3)] + [_floats_cells(sig[:, i]) for i in range(3)]
    cols += [_floats_cells(np.asarray(tr.attitude_sigma, float)[:, i]) for i in range(3)]
    cols += [_ints_cells(tr.landmarks_in_view)]
    write_text(out / "trajectory.csv", _csv_text(TRAJECTORY_COLUMNS + TRAJECTORY_EXTRA_COLUMNS, cols))
    s = {"estimator": tr.estimator, "landmark_alignment_angle": tr.o_la,
         "landmark_alignment_sigma": tr.o_la_sigma, "frames": len(tr),
         "frames_with_landmarks": int(np.sum(tr.with_landmarks))}
    s.update(tr.info.as_summary())
    s.update(summary or {})
    write_text(out / "summary.json", json.dumps(json_safe(s), indent=2, allow_nan=False) + "\n")
    return out


def read_summary(path) -> dict:
    """Read an estimator's summary.json (a JSON object with the spec's required keys)."""
    path = Path(path)
    text = _read_text(path, MAX_JSON_BYTES)
    try:
        data = json.loads(text)
    except (ValueError, RecursionError) as exc:
        line = getattr(exc, "lineno", None)
        raise _err(path, f"not valid JSON ({getattr(exc, 'msg', type(exc).__name__)})", line) from None
    if not isinstance(data, dict):
        raise _err(path, f"expected a JSON object, got {type(data).__name__}")
    missing = [k for k in SUMMARY_KEYS if k not in data]
    if missing:
        raise _err(path, f"missing key(s) {', '.join(missing)}")
    return data


def read_trajectory_csv(path) -> Trajectory:
    """Read an estimator's trajectory.csv back into a :class:`Trajectory`.

    The full covariance is not stored: ``position_cov`` is diagonal from ``sigma_x..z``;
    ``R_L_B`` is rebuilt from the Z-Y-X Euler angles.  Missing ``sigma_roll..yaw`` give NaN,
    a missing ``landmarks_in_view`` gives zeros.  ``o_la``, its sigma, the estimator name and
    the rest of the summary (as ``info``) come from ``summary.json`` beside it when present
    (else NaN / ``"unknown"``).
    """
    path = Path(path)
    tab = _read_csv(path, TRAJECTORY_COLUMNS)
    t = tab.floats("t")
    tab.increasing("t", t)
    p = np.stack([tab.floats(c) for c in ("x", "y", "z")], axis=1)
    roll, pitch, yaw = (tab.floats(c) for c in ("roll", "pitch", "yaw"))
    sig = np.stack([tab.floats(c, allow_nan=True) for c in ("sigma_x", "sigma_y", "sigma_z")], axis=1)
    att = np.stack([tab.floats(c, allow_nan=True) if tab.has(c) else np.full(len(t), np.nan)
                    for c in ("sigma_roll", "sigma_pitch", "sigma_yaw")], axis=1)
    liv = tab.ints("landmarks_in_view", minimum=0) if tab.has("landmarks_in_view") else np.zeros(len(t), int)
    cov = np.zeros((len(t), 3, 3))
    idx = np.arange(3)
    cov[:, idx, idx] = sig**2
    summary_path = path.parent / "summary.json"
    info = read_summary(summary_path) if summary_path.exists() else {}

    def _num(key):
        v = info.get(key)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan

    estimator = info.get("estimator") if isinstance(info.get("estimator"), str) else "unknown"
    rest = {k: v for k, v in info.items() if k not in ("estimator", "landmark_alignment_angle",
                                                       "landmark_alignment_sigma")}
    return Trajectory(t=t, p_L=p, R_L_B=euler_zyx_to_matrix(roll, pitch, yaw).reshape(len(t), 3, 3),
                      position_cov=cov, attitude_sigma=att, o_la=_num("landmark_alignment_angle"),
                      o_la_sigma=_num("landmark_alignment_sigma"), landmarks_in_view=liv,
                      estimator=estimator, info=RunInfo.from_mapping(rest))


def read_tum(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a TUM trajectory ``t x y z qx qy qz qw`` (whitespace-separated, ``#`` comments).

    Returns ``t`` (n,), ``p`` (n, 3), ``q`` (n, 4) in TUM order as written (not
    renormalised; norms must be 1 to 1e-2); ``t`` non-decreasing (real third-party files,
    e.g. evo's EuRoC estimate, repeat time stamps).
    """
    path = Path(path)
    text = _read_text(path)
    rows, lines = [], []
    for n, line in _split_lines(text):
        cells = line.split()
        if len(cells) != 8:
            raise _err(path, f"expected 8 numbers 't x y z qx qy qz qw', got {len(cells)} fields", n)
        for c in cells:
            if not _NUMBER.fullmatch(c) or not math.isfinite(float(c)):
                raise _err(path, f"expected a finite number, got {_show(c)}", n)
        rows.append([float(c) for c in cells])
        lines.append(n)
    if not rows:
        raise _err(path, "no poses, expected lines 't x y z qx qy qz qw'")
    a = np.array(rows)
    d = np.diff(a[:, 0])
    if np.any(d < 0):
        i = int(np.flatnonzero(d < 0)[0]) + 1
        raise _err(path, f"t = {float(a[i, 0])!r} is before {float(a[i - 1, 0])!r} on line {lines[i - 1]}; "
                   f"expected non-decreasing times", lines[i])
    _check_unit(path, a[:, 4:8], lines, TUM_QUAT_NORM_TOL)
    return a[:, 0].copy(), a[:, 1:4].copy(), a[:, 4:8].copy()
