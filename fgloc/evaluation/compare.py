"""``fgloc evaluate``: compare an estimate file with a reference file, as ``evo_ape`` does.

:func:`compare_files` reads both (TUM, EuRoC CSV, or the spec's groundtruth.csv /
trajectory.csv), associates them by nearest time within ``max_dt`` (evo's rule), optionally
aligns the estimate (Umeyama SE(3) / Sim(3), or yaw + translation), and returns the APE
(translation and, when both files carry orientation, rotation angle), per-axis errors, the
relative error and, for a trajectory.csv estimate, the share inside 3 sigma.  With
``out_dir`` it writes ``evaluation.json`` and ``ape.png`` atomically.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fgloc.atomic import write_text
from fgloc.errors import FglocError
from fgloc.evaluation import metrics
from fgloc.evaluation.settings import EvaluationConfig
from fgloc.evaluation.trajectory_files import PoseSeries, landmarks_in_view, read_poses


@dataclass(frozen=True)
class FileComparison:
    """The result of :func:`compare_files`; ``summary`` is what evaluation.json holds."""

    ref: PoseSeries
    est: PoseSeries
    t: np.ndarray              # (k,) reference times of the pairs
    ape: metrics.ApeResult
    err: np.ndarray            # (k, 3) est' - ref, metres
    summary: dict[str, Any]

    def table(self) -> str:
        """The human-readable table ``fgloc evaluate`` prints."""
        s = self.summary
        over = ("frames with landmarks in view" if s["frames"] == "with-landmarks" else
                "all frames" if s["headline"]["frames_with_landmarks"] is not None else
                "all frames (the estimate does not say which had landmarks in view)")
        lines = [f"APE w.r.t. translation (m), align={s['align']}, {s['pairs']} pairs over {over} "
                 f"of {s['ref_poses']} reference / {s['est_poses']} estimate poses (max_dt {s['max_dt']} s)"]
        for k in ("rmse", "mean", "median", "std", "min", "max", "sse"):
            lines.append(f"  {k:>7s}  {s['ape'][k]:.6f}")
        if "ape_rotation_deg" in s:
            r = s["ape_rotation_deg"]
            lines.append(f"APE w.r.t. rotation angle (deg): rmse {r['rmse']:.4f}  mean {r['mean']:.4f}  max {r['max']:.4f}")
        lines.append("per axis (m)          x          y          z")
        lines.append("  mean |e|   " + "".join(f"{v:11.6f}" for v in s["mae_xyz"]))
        lines.append("  rmse       " + "".join(f"{v:11.6f}" for v in s["rmse_xyz"]))
        if "share_inside_3sigma_xyz" in s:
            lines.append("  in 3 sigma " + "".join(f"{v:11.4f}" for v in s["share_inside_3sigma_xyz"]))
        if s.get("relative") is not None:
            r = s["relative"]
            lines.append(f"RPE over {r['delta']} {r['unit']}: translation rmse {r['translation']['rmse']:.6f} m "
                         f"({r['translation']['n']} pairs)")
        h = s["headline"]
        if h["frames_with_landmarks"] is not None:
            lines.append(metrics.format_headline(h))
        else:
            lines.append(f"{metrics.ALL_FRAMES_NAME} ({h['frames_all']}): {1000 * h['rmse_3d_all_frames']:.2f} mm")
        if s["align"] != "none":
            a = s["alignment"]
            lines.append(f"alignment: yaw {np.degrees(a['yaw_rad']):.4f} deg, t = "
                         f"[{a['t'][0]:.4f}, {a['t'][1]:.4f}, {a['t'][2]:.4f}] m, scale {a['s']:.6f}")
        return "\n".join(lines)


#: What ``--frames`` may select: the frames with landmarks in view (the default: what a
#: flight measures) or every associated frame.
FRAME_SELECTIONS = ("with-landmarks", "all")

#: A Sim(3) alignment scale outside this range says the two trajectories are not one motion.
SIM3_SCALE_RANGE = (1e-2, 1e2)


def compare_files(ref_path: str | Path, est_path: str | Path, align: str | None = None,
                  max_dt: float | None = None, out_dir: str | Path | None = None,
                  config: EvaluationConfig | None = None, offset: float = 0.0,
                  frames: str = "with-landmarks") -> FileComparison:
    """Evaluate the estimate file ``est_path`` against the reference ``ref_path``.

    Parameters
    ----------
    ref_path, est_path : pose files (reference first, as ``evo_ape`` takes them)
    align : ``none``, ``se3``, ``sim3`` or ``yaw`` (default from the config)
    max_dt : seconds, association tolerance (default from the config, 0.01 as evo)
    out_dir : folder for evaluation.json and ape.png, or None
    offset : seconds added to the estimate's times before association
    frames : ``with-landmarks`` (the APE, alignment and RPE over the estimate's frames with
        landmarks in view, when the estimate says which: a trajectory.csv, or a trajectory.tum
        beside one) or ``all``; the summary's ``headline`` holds both RMSEs either way

    Raises
    ------
    FglocError when the files cannot be read, no time matches, or alignment is degenerate.
    """
    cfg = config or EvaluationConfig()
    align = cfg.align if align is None else align
    max_dt = cfg.max_dt if max_dt is None else float(max_dt)
    if not (np.isfinite(max_dt) and max_dt >= 0):
        raise FglocError(f"max_dt (--max-dt): expected seconds >= 0, got {max_dt}")
    ref = read_poses(ref_path)
    est = read_poses(est_path)
    if frames not in FRAME_SELECTIONS:
        raise FglocError(f"frames (--frames): expected one of {', '.join(FRAME_SELECTIONS)}, got {frames!r}")
    i_ref, i_est = metrics.associate(ref.t, est.t, max_dt=max_dt, offset=offset)
    if len(i_ref) < 2:
        raise FglocError(f"{est.path}: only {len(i_ref)} pose(s) lie within {max_dt} s of a pose in {ref.path}; "
                         "check the clocks or raise --max-dt")
    in_view = landmarks_in_view(est)
    vis_all = None if in_view is None else in_view[i_est]
    i_ref_all, i_est_all = i_ref, i_est
    selected = "all"
    if frames == "with-landmarks" and vis_all is not None:
        if vis_all.sum() < 2:
            raise FglocError(f"{est.path}: only {int(vis_all.sum())} of the {len(i_est)} associated frames had "
                             "landmarks in view; evaluate with --frames all")
        i_ref, i_est, selected = i_ref[vis_all], i_est[vis_all], "with-landmarks"
    with_R = ref.R is not None and est.R is not None
    try:
        a = metrics.ape(ref.p[i_ref], est.p[i_est], ref.R[i_ref] if with_R else None,
                        est.R[i_est] if with_R else None, align=align)
    except ValueError as exc:
        raise FglocError(f"{est.path}: {exc}") from None
    scale = float(a.alignment.s)
    if not (np.isfinite(scale) and SIM3_SCALE_RANGE[0] <= scale <= SIM3_SCALE_RANGE[1]):
        raise FglocError(f"{est.path}: the Sim(3) alignment's scale is {scale:.6g}: the estimate spans "
                         f"{float(np.ptp(est.p[i_est], axis=0).max()):.6g} m, the reference "
                         f"{float(np.ptp(ref.p[i_ref], axis=0).max()):.6g} m; not the same motion (units, another "
                         "flight, a constant trajectory?)")
    err = metrics.position_errors(ref.p[i_ref], a.p_est_aligned)
    if not (np.all(np.isfinite(err)) and np.isfinite(a.stats.rmse)):
        raise FglocError(f"{est.path}: the errors against {ref.path} are not finite numbers")
    summary: dict[str, Any] = {
        "reference": str(ref.path), "estimate": str(est.path),
        "reference_format": ref.format, "estimate_format": est.format,
        "ref_poses": len(ref), "est_poses": len(est), "pairs": int(len(i_ref)),
        "max_dt": max_dt, "offset": offset, "align": align,
        "ape_rmse": a.stats.rmse, "ape": a.stats.as_dict(),
        "mae_xyz": [float(v) for v in metrics.mean_absolute_error(err)],
        "rmse_xyz": [float(v) for v in metrics.rmse(err)],
        "alignment": a.alignment.as_dict(),
        "frames": selected,
        "frames_requested": frames,
    }
    p_all, _ = a.alignment.apply(est.p[i_est_all], None)        # the same alignment over every pair
    errors_all = np.linalg.norm(ref.p[i_ref_all] - p_all, axis=1)
    summary["headline"] = (metrics.headline(errors_all, vis_all) if vis_all is not None else
                           dict(metrics.headline(errors_all, np.zeros(len(errors_all), bool)),
                                frames_with_landmarks=None))
    if with_R:
        summary["ape_rotation_deg"] = a.rotation_stats.as_dict()
        eul = metrics.euler_errors_deg(ref.R[i_ref], a.R_est_aligned)
        summary["mae_rpy_deg"] = [float(v) for v in metrics.mean_absolute_error(eul)]
    if est.sigma is not None:
        sig = a.alignment.s * np.abs(est.sigma[i_est])   # axis-wise sigmas; exact only without rotation
        if align == "none":
            summary["share_inside_3sigma_xyz"] = [float(v) for v in metrics.share_inside_3sigma(err, sig, cfg.sigma_k)]
        summary["mean_sigma_xyz"] = [float(v) for v in np.mean(sig, axis=0)]
    summary["relative"] = None
    try:
        rel = metrics.relative_error(ref.p[i_ref], a.p_est_aligned, cfg.relative_delta, cfg.relative_unit,
                                     ref.R[i_ref] if with_R else None, a.R_est_aligned if with_R else None,
                                     t=ref.t[i_ref])
        if len(rel.pairs):
            summary["relative"] = {"delta": cfg.relative_delta, "unit": cfg.relative_unit,
                                   "translation": rel.translation_stats.as_dict(),
                                   "rotation_deg": rel.rotation_stats.as_dict() if with_R else None}
    except ValueError:
        pass
    result = FileComparison(ref, est, ref.t[i_ref], a, err, summary)
    if out_dir is not None:
        write_comparison(result, out_dir, cfg)
    return result


def write_comparison(result: FileComparison, out_dir: str | Path, config: EvaluationConfig | None = None) -> Path:
    """Write ``evaluation.json`` and ``ape.png`` into ``out_dir``; returns the JSON path."""
    from fgloc.evaluation import plots
    cfg = config or EvaluationConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig = plots.plot_ape(result.t - result.t[0], result.ape.errors, result.err, result.ape.stats,
                         title=f"APE ({result.summary['align']}): {result.est.path.name} vs {result.ref.path.name}")
    plots.save_figure(fig, out / "ape.png", dpi=cfg.figure_dpi)
    summary = dict(result.summary, figures=["ape.png"])
    return write_text(out / "evaluation.json", json.dumps(summary, indent=2, allow_nan=True) + "\n")
