"""Figures in the thesis's conventions (metres, equal axes, k-sigma ellipses every k-th step).

Every function returns a matplotlib ``Figure`` (Agg backend, no display needed); save with
:func:`save_figure` (atomic) or embed with :func:`figure_png_bytes`.  Inputs are numpy arrays
and the project's numpy dataclasses (``Trajectory``, ``TrajectoryEvaluation``, ``LandmarkMap``).
This is the only evaluation module that imports matplotlib.
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import numpy as np  # noqa: E402

from fgloc.atomic import write_bytes  # noqa: E402

#: Colours per estimator (the thesis draws its UKF in red and the DGPS baseline in black).
COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:cyan", "tab:olive")
REF_STYLE = dict(color="black", marker=".", linestyle="none", markersize=3)
LANDMARK_FACE = "#f4a6c8"     # the thesis's pink squares


def colour(i: int) -> str:
    return COLOURS[i % len(COLOURS)]


#: The thesis UKF keeps the thesis's red, the default smoother blue; the others share the rest.
OTHER_COLOURS = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:cyan", "tab:olive", "tab:pink", "tab:gray")


def colour_map(names: Sequence[str], ukf: str | None = "ukf", default_smoother: str | None = None) -> dict[str, str]:
    """One distinct colour per estimator name for every figure of a report: ``ukf`` red,
    ``default_smoother`` blue, the others in turn from :data:`OTHER_COLOURS`."""
    out: dict[str, str] = {}
    rest = iter(OTHER_COLOURS * (1 + len(names) // len(OTHER_COLOURS)))
    for n in names:
        out[n] = "tab:red" if n == ukf else "tab:blue" if n == default_smoother else next(rest)
    return out


def _colours(trajectories: Sequence, colours: Sequence[str] | None) -> list[str]:
    return list(colours) if colours is not None else [colour(i) for i in range(len(trajectories))]


def fitted_limits(values: Sequence[np.ndarray], margin: float = 1.15) -> tuple[float, float]:
    """Symmetric y-limits (-a, a) holding every finite value of ``values`` (arrays), times ``margin``."""
    v = np.concatenate([np.abs(np.asarray(x, float)).ravel() for x in values] or [np.zeros(1)])
    v = v[np.isfinite(v)]
    a = float(v.max()) * margin if v.size and v.max() > 0 else 1.0
    return -a, a


def figure_png_bytes(fig: Figure, dpi: int = 110) -> bytes:
    """PNG bytes of ``fig`` (the figure is closed)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def save_figure(fig: Figure, path: str | Path, dpi: int = 110) -> bytes:
    """Write ``fig`` as a PNG atomically and return the bytes (the figure is closed)."""
    data = figure_png_bytes(fig, dpi)
    write_bytes(path, data)
    return data


def ellipse_xy(mean: np.ndarray, cov: np.ndarray, k: float = 3.0, n: int = 48) -> np.ndarray:
    """Points (n, 2) of the k-sigma ellipse of a 2-D Gaussian (``cov`` (2, 2), m^2)."""
    cov = 0.5 * (np.asarray(cov, float) + np.asarray(cov, float).T)
    w, V = np.linalg.eigh(cov)
    a = np.linspace(0.0, 2.0 * np.pi, n)
    circle = np.stack([np.cos(a), np.sin(a)], 1)
    return np.asarray(mean, float)[:2] + k * (circle * np.sqrt(np.clip(w, 0.0, None))) @ V.T


def _landmark_outline(landmarks, landmark_id: int) -> np.ndarray:
    """Board outline (5, 2) in L: the squares around the inner corners (spec section 3)."""
    from fgloc.frames import rot_z
    s = landmarks.square_size
    cols, rows = landmarks.squares
    own = np.array([[-s, -s], [(cols - 1) * s, -s], [(cols - 1) * s, (rows - 1) * s], [-s, (rows - 1) * s], [-s, -s]])
    lm = landmarks.by_id()[landmark_id]
    R = rot_z(lm.yaw)[:2, :2]
    return own @ R.T + np.asarray(lm.position, float)[:2]


def draw_landmarks(ax, landmarks, label: bool = True) -> None:
    """Pink board squares with their ids, in L (metres)."""
    for j, lm in enumerate(landmarks.landmarks):
        xy = _landmark_outline(landmarks, lm.id)
        ax.fill(xy[:, 0], xy[:, 1], facecolor=LANDMARK_FACE, edgecolor="#c2185b", linewidth=0.6,
                zorder=1, label="landmarks" if (label and j == 0) else None)
        ax.text(lm.position[0], lm.position[1], str(lm.id), fontsize=6, ha="left", va="bottom", zorder=2)


def _data_box(point_sets, margin: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners around the points; ellipses are left out so that one huge prior
    covariance cannot shrink the flight to a dot."""
    pts = np.concatenate([np.asarray(p, float).reshape(-1, 2) for p in point_sets if len(p)] or [np.zeros((1, 2))])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        pts = np.zeros((1, 2))
    return pts.min(axis=0) - margin, pts.max(axis=0) + margin


def plot_ape(t: np.ndarray, errors: np.ndarray, err_xyz: np.ndarray, stats, title: str = "APE") -> Figure:
    """Absolute error over time with its rmse / mean / median (as evo plots it) and per axis;
    ``errors`` (n,), ``err_xyz`` (n, 3) and ``stats`` in metres, drawn in millimetres."""
    mm = 1000.0
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    ax0.plot(t, mm * np.asarray(errors), color="tab:gray", linewidth=1.0, label="APE")
    for val, name, ls in ((stats.rmse, "rmse", "-"), (stats.mean, "mean", "--"), (stats.median, "median", ":")):
        ax0.axhline(mm * val, color="tab:red", linestyle=ls, linewidth=1.0, label=f"{name} {mm * val:.2f} mm")
    ax0.set_ylabel("APE [mm]")
    ax0.set_title(title, fontsize=9)
    ax0.legend(fontsize=7, loc="upper right")
    for i, axis in enumerate("xyz"):
        ax1.plot(t, mm * np.asarray(err_xyz)[:, i], linewidth=0.8, color=colour(i), label=f"{axis} error")
    ax1.axhline(0.0, color="black", linewidth=0.5)
    ax1.set_xlabel("time since first pair [s]")
    ax1.set_ylabel("error (est - ref) [mm]")
    ax1.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def plot_xy(trajectories: Sequence, reference: tuple[np.ndarray, np.ndarray] | None = None,
            landmarks=None, ellipse_every: int = 3, k: float = 3.0, colours: Sequence[str] | None = None) -> Figure:
    """Thesis Fig. 7.3: horizontal trajectory in L, to scale, with landmark squares and
    k-sigma position ellipses every ``ellipse_every`` frames; ``reference`` is (t, p_L);
    ``colours``: one per trajectory (default :func:`colour` by position)."""
    cols = _colours(trajectories, colours)
    lo, hi = _data_box([tr.p_L[:, :2] for tr in trajectories]
                       + ([reference[1][:, :2]] if reference is not None else [])
                       + ([np.array([lm.position[:2] for lm in landmarks.landmarks])] if landmarks is not None else []))
    span = hi - lo
    height = float(np.clip(6.0 * span[1] / max(span[0], 1e-9), 3.5, 10.0))
    width = float(np.clip(height * span[0] / max(span[1], 1e-9), 4.5, 10.0))
    fig, ax = plt.subplots(figsize=(width + 2.5, height + 0.8))
    if landmarks is not None:
        draw_landmarks(ax, landmarks)
    if reference is not None:
        ax.plot(reference[1][:, 0], reference[1][:, 1], **REF_STYLE, label="reference")
    for i, tr in enumerate(trajectories):
        c = cols[i]
        ax.plot(tr.p_L[:, 0], tr.p_L[:, 1], "-", color=c, linewidth=0.8, alpha=0.8)
        ax.plot(tr.p_L[:, 0], tr.p_L[:, 1], ".", color=c, markersize=3, label=tr.estimator)
        for n in range(0, len(tr), max(int(ellipse_every), 1)):
            P = tr.position_cov[n, :2, :2]
            if np.all(np.isfinite(P)):
                e = ellipse_xy(tr.p_L[n], P, k)
                ax.plot(e[:, 0], e[:, 1], color=c, linewidth=0.5, alpha=0.6)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")          # to scale (thesis Fig. 7.3)
    ax.set_xlabel("X-position [m]")
    ax.set_ylabel("Y-position [m]")
    ax.set_title(f"XY trajectory in L with {k:g}-sigma ellipses every {ellipse_every} frames", fontsize=9)
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    return fig


def plot_altitude(trajectories: Sequence, reference: tuple[np.ndarray, np.ndarray] | None = None,
                  k: float = 3.0, colours: Sequence[str] | None = None) -> Figure:
    """Thesis Fig. 7.4: altitude Z in L over time with k-sigma bands."""
    cols = _colours(trajectories, colours)
    fig, ax = plt.subplots(figsize=(8, 4))
    t0 = min([tr.t[0] for tr in trajectories] + ([reference[0][0]] if reference is not None else []))
    if reference is not None:
        ax.plot(reference[0] - t0, reference[1][:, 2], **REF_STYLE, label="reference")
    for i, tr in enumerate(trajectories):
        c = cols[i]
        s = tr.position_sigma[:, 2]
        ax.plot(tr.t - t0, tr.p_L[:, 2], ".-", color=c, markersize=3, linewidth=0.8, label=tr.estimator)
        ax.fill_between(tr.t - t0, tr.p_L[:, 2] - k * s, tr.p_L[:, 2] + k * s, color=c, alpha=0.12, linewidth=0)
    zs = [tr.p_L[:, 2] for tr in trajectories] + ([reference[1][:, 2]] if reference is not None else [])
    z = np.concatenate(zs)
    z = z[np.isfinite(z)]
    if z.size:
        ax.set_ylim(z.min() - 0.5, z.max() + 0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("Z-altitude [m]")
    ax.set_title(f"Altitude with {k:g}-sigma bands", fontsize=9)
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _shade_blind(ax, t: np.ndarray, seen: np.ndarray) -> None:
    """Shade stretches without landmarks (light yellow)."""
    if len(t) < 2:
        return
    blind = ~np.asarray(seen, bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], blind.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color="#fff3c4", zorder=0, linewidth=0)


def plot_axis_errors(ev, k: float = 3.0, t0: float | None = None, colour: str = "tab:red",
                     unit: str = "mm", fit_to_landmarks: bool = True) -> Figure:
    """Thesis Fig. 7.5 (a)-(c): per-axis error (est - ref) with grey k-sigma bands; frames
    without landmarks shaded.  ``ev`` is a :class:`~fgloc.evaluation.metrics.TrajectoryEvaluation`.
    ``unit``: "mm" (default) or "m"; ``fit_to_landmarks`` (default): y-limits fitted to the
    frames with landmarks in view, so the millimetres there show (the unobserved climb and
    landing may leave the axes)."""
    return plot_errors_compared([(ev.estimator, colour, ev)], k, t0, unit, fit_to_landmarks,
                                title=f"{ev.estimator}: position error with {k:g}-sigma bands (shaded: no landmark in view)")


def plot_errors_compared(series: Sequence[tuple[str, str, object]], k: float = 3.0, t0: float | None = None,
                         unit: str = "mm", fit_to_landmarks: bool = True, title: str = "") -> Figure:
    """Per-axis position error (est - ref) of several estimators over time, each in its own
    colour with its own k-sigma band (a light fill of that colour; grey for a single one).

    ``series``: ``(label, colour, TrajectoryEvaluation)``.  ``unit``: "m" or "mm".  With
    ``fit_to_landmarks`` the y-limits hold the errors and bands of the frames with landmarks
    in view only, so that a stretch without landmarks (a growing prior) cannot flatten the
    rest; the figure says so.  Statistics in the legend are over those frames too.
    """
    scale = {"m": 1.0, "mm": 1000.0}[unit]
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 6.8), sharex=True)
    first = series[0][2]
    t_start = min(float(ev.t[0]) for _, _, ev in series) if t0 is None else t0
    single = len(series) == 1
    for i, (ax, name) in enumerate(zip(axes, ("X", "Y", "Z"))):
        _shade_blind(ax, first.t - t_start, first.with_landmarks)
        fitted = []
        for label, c, ev in series:
            t = ev.t - t_start
            e, s = scale * ev.err[:, i], scale * ev.sigma[:, i]
            ax.fill_between(t, -k * s, k * s, color="0.75" if single else c, alpha=1.0 if single else 0.15,
                            linewidth=0, label=f"±{k:g} sigma" if single else None)
            mae = ev.summary.get("mae_xyz_with_landmarks") or ev.summary["mae_xyz"]
            ax.plot(t, e, ".-", color=c, markersize=2.5, linewidth=0.7,
                    label=(f"error, mean |e| {scale * mae[i]:.3g} {unit}" if single
                           else f"{label}: mean |e| {scale * mae[i]:.3g} {unit}"))
            seen = np.asarray(ev.with_landmarks, bool) if fit_to_landmarks else np.ones(len(t), bool)
            if seen.any():
                fitted += [e[seen], k * s[seen]]
        ax.axhline(0.0, color="black", linewidth=0.5)
        if fit_to_landmarks and fitted:
            ax.set_ylim(*fitted_limits(fitted))
        ax.set_ylabel(f"{name}-error [{unit}]")
        ax.legend(fontsize=7, loc="upper right")
    note = " (y axes fitted to the frames with landmarks in view)" if fit_to_landmarks else ""
    axes[0].set_title((title or f"Position error with {k:g}-sigma bands; shaded: no landmark in view") + note,
                      fontsize=9)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def plot_difference(t: np.ndarray, diff: np.ndarray, sigma_a: np.ndarray, sigma_b: np.ndarray,
                    seen: np.ndarray, labels: tuple[str, str], k: float = 3.0, unit: str = "mm") -> Figure:
    """The difference of two estimates per L axis (a - b, ``diff`` (n, 3) metres) with the
    k-sigma band of each estimator's own sigma (``sigma_a``, ``sigma_b`` (n, 3) metres), y axes
    fitted to the frames with landmarks in view (``seen``)."""
    scale = {"m": 1.0, "mm": 1000.0}[unit]
    t = np.asarray(t, float) - float(t[0])
    seen = np.asarray(seen, bool)
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 6.8), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ("X", "Y", "Z"))):
        _shade_blind(ax, t, seen)
        sa, sb = scale * sigma_a[:, i], scale * sigma_b[:, i]
        ax.fill_between(t, -k * sa, k * sa, color="tab:red", alpha=0.15, linewidth=0, label=f"±{k:g} sigma {labels[0]}")
        ax.fill_between(t, -k * sb, k * sb, color="tab:blue", alpha=0.15, linewidth=0, label=f"±{k:g} sigma {labels[1]}")
        d = scale * diff[:, i]
        ax.plot(t, d, ".-", color="black", markersize=2.5, linewidth=0.7, label=f"{labels[0]} - {labels[1]}")
        ax.axhline(0.0, color="black", linewidth=0.5)
        if seen.any():
            ax.set_ylim(*fitted_limits([d[seen], k * sa[seen], k * sb[seen]]))
        ax.set_ylabel(f"{name} [{unit}]")
        ax.legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"{labels[0]} minus {labels[1]} with each one's {k:g}-sigma band "
                      "(y axes fitted to the frames with landmarks in view; shaded: none in view)", fontsize=9)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def plot_orientation(trajectories: Sequence, reference: tuple[np.ndarray, np.ndarray] | None = None,
                     colours: Sequence[str] | None = None) -> Figure:
    """Thesis Fig. 7.5 (d): roll, pitch, yaw of R_L_B (degrees); ``reference`` is (t, R_L_B)."""
    cols = _colours(trajectories, colours)
    from fgloc.frames import matrix_to_euler_zyx
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    t0 = min(tr.t[0] for tr in trajectories)
    if reference is not None:
        rpy = np.degrees(np.stack(matrix_to_euler_zyx(reference[1]), -1))
        for i in range(3):
            axes[i].plot(reference[0] - t0, rpy[:, i], **REF_STYLE, label="reference")
    for j, tr in enumerate(trajectories):
        rpy = np.degrees(tr.rpy)
        for i in range(3):
            axes[i].plot(tr.t - t0, rpy[:, i], "-", color=cols[j], linewidth=0.8, label=tr.estimator)
    for ax, name in zip(axes, ("roll", "pitch", "yaw")):
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(True, linewidth=0.3)
    axes[0].set_title("Orientation of the body in L (Z-Y-X Euler angles of R_L_B)", fontsize=9)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def plot_covariance_update(p_before: np.ndarray, P_before: np.ndarray, p_after: np.ndarray,
                           P_after: np.ndarray, k: float = 3.0, title: str = "") -> Figure:
    """Thesis Fig. 7.6: XY mean and k-sigma ellipse before (blue) and after (red) one
    measurement update; equal axes, metres."""
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    for p, P, c, name in ((p_before, P_before, "tab:blue", "before update"), (p_after, P_after, "tab:red", "after update")):
        e = ellipse_xy(p, np.asarray(P)[:2, :2], k)
        ax.plot(e[:, 0], e[:, 1], color=c, linewidth=1.2)
        s = np.sqrt(np.diag(np.asarray(P)[:2, :2]))
        ax.plot(p[0], p[1], "o", color=c, label=f"{name}: sigma x {100 * s[0]:.2f} cm, y {100 * s[1]:.2f} cm")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X-position [m]")
    ax.set_ylabel("Y-position [m]")
    ax.set_title(title or f"{k:g}-sigma position ellipse before and after a measurement update", fontsize=9)
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def plot_visibility(t_frames: np.ndarray, det_t: np.ndarray, det_id: np.ndarray,
                    landmark_ids: Sequence[int], in_view: np.ndarray | None = None) -> Figure:
    """Landmark-visibility timeline: one row per landmark id, a tick per frame it was seen;
    below, the number of landmarks measured per frame."""
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(8, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    t0 = float(t_frames[0]) if len(t_frames) else 0.0
    ids = list(landmark_ids)
    row = {lid: r for r, lid in enumerate(ids)}
    det_id = np.asarray(det_id, int)
    known = np.isin(det_id, ids)
    ax0.scatter(np.asarray(det_t)[known] - t0, [row[i] for i in det_id[known]], marker="|", s=40, color="tab:blue")
    if (~known).any():
        ax0.scatter(np.asarray(det_t)[~known] - t0, np.full((~known).sum(), -1), marker="x", s=15, color="tab:red",
                    label="unknown id")
        ax0.legend(fontsize=7)
    ax0.set_yticks(range(len(ids)), [str(i) for i in ids], fontsize=6)
    ax0.set_ylabel("landmark id")
    ax0.set_title("Landmark visibility", fontsize=9)
    ax0.grid(True, axis="x", linewidth=0.3)
    counts = np.asarray(in_view) if in_view is not None else np.zeros(len(t_frames))
    ax1.step(np.asarray(t_frames) - t0, counts, where="mid", color="black", linewidth=0.8)
    ax1.set_ylabel("in view")
    ax1.set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def plot_nees(series: Sequence[tuple[str, np.ndarray, np.ndarray]], band: tuple[float, float],
              dof: int, title: str = "") -> Figure:
    """NEES over time per estimator (``(label, t, nees)``) against its chi-square band."""
    fig, ax = plt.subplots(figsize=(8, 3.8))
    t0 = min(s[1][0] for s in series) if series else 0.0
    for i, (label, t, q) in enumerate(series):
        ax.semilogy(t - t0, np.clip(q, 1e-3, None), ".-", color=colour(i), markersize=2, linewidth=0.6, label=label)
    ax.axhspan(band[0], band[1], color="tab:green", alpha=0.15, label=f"chi-square band [{band[0]:.2f}, {band[1]:.2f}]")
    ax.axhline(dof, color="tab:green", linewidth=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("position NEES")
    ax.set_title(title or f"Position NEES ({dof} dof)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", linewidth=0.3)
    fig.tight_layout()
    return fig


def plot_residuals(landmark_ids: Sequence[int], rms_normalised: np.ndarray, rms_offset: np.ndarray,
                   flag_sigma: float, flagged: Sequence[int] = (), title: str = "") -> Figure:
    """Per-landmark RMS offset of the measured landmark position from the map, normalised by
    the robust spread of all offsets (a misplaced landmark stands out), and in centimetres."""
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    x = np.arange(len(landmark_ids))
    flagged = set(int(i) for i in flagged)
    cols = ["tab:red" if int(lid) in flagged else "tab:blue" for lid in landmark_ids]
    ax0.bar(x, rms_normalised, color=cols)
    ax0.axhline(flag_sigma, color="tab:red", linestyle="--", linewidth=0.8, label=f"flag above {flag_sigma:g}")
    ax0.axhline(1.0, color="black", linewidth=0.5)
    ax0.set_ylabel("RMS normalised offset")
    ax0.set_title(title or "Per-landmark residuals: measured minus mapped position (red: flagged)", fontsize=9)
    ax0.legend(fontsize=7)
    ax1.bar(x, 100 * np.asarray(rms_offset), color=cols)
    ax1.set_ylabel("RMS offset [cm]")
    ax1.set_xticks(x, [str(i) for i in landmark_ids], fontsize=7)
    ax1.set_xlabel("landmark id")
    fig.tight_layout()
    return fig


def plot_o_la(labels: Sequence[str], values: np.ndarray, sigmas: np.ndarray, truth: float | None = None,
              k: float = 3.0) -> Figure:
    """The estimated landmark alignment angle O_LA per estimator with k-sigma bars (degrees)."""
    fig, ax = plt.subplots(figsize=(6, 0.5 + 0.5 * max(len(labels), 1) + 1))
    y = np.arange(len(labels))
    v = np.degrees(np.asarray(values, float))
    s = np.degrees(np.asarray(sigmas, float))
    ax.errorbar(v, y, xerr=np.where(np.isfinite(s), k * s, 0.0), fmt="o", color="tab:red", capsize=3)
    if truth is not None:
        ax.axvline(np.degrees(truth), color="black", linestyle="--", linewidth=0.8, label="true O_LA")
        ax.legend(fontsize=7)
    ax.set_yticks(y, labels, fontsize=7)
    ax.set_xlabel(f"O_LA [deg] (bars: ±{k:g} sigma)")
    ax.set_title("Landmark alignment angle", fontsize=9)
    ax.grid(True, axis="x", linewidth=0.3)
    fig.tight_layout()
    return fig


def plot_monte_carlo_nees(t: np.ndarray, anees: dict[str, np.ndarray], band: tuple[float, float], dof: int,
                          runs: int) -> Figure:
    """Average NEES over ``runs`` Monte Carlo runs per frame, against the chi-square band of
    the average (``chi2(runs * dof) / runs``)."""
    fig, ax = plt.subplots(figsize=(8, 3.8))
    for i, (label, q) in enumerate(anees.items()):
        ax.semilogy(t - t[0], np.clip(q, 1e-3, None), "-", color=colour(i), linewidth=0.8, label=label)
    ax.axhspan(band[0], band[1], color="tab:green", alpha=0.15,
               label=f"95% band for {runs} runs [{band[0]:.2f}, {band[1]:.2f}]")
    ax.axhline(dof, color="tab:green", linewidth=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("average position NEES")
    ax.set_title(f"Monte Carlo consistency over {runs} runs", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", linewidth=0.3)
    fig.tight_layout()
    return fig
