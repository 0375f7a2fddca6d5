"""The calibration figure (matplotlib, Agg): where the board's corners fell in the image
(coverage; outlier views in red) and the reprojection residuals as magnified arrows, with
each view's RMS beside them."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_calibration(result, path) -> Path:
    """Write the coverage and residual figure of a
    :class:`~fgloc.vision.calibration.CalibrationResult` to ``path`` (png/pdf), atomically."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fgloc.atomic import atomic_path

    w, h = result.camera.image_size
    out = set(result.outliers)
    fig, axes = plt.subplots(1, 3, figsize=(17, 5), gridspec_kw={"width_ratios": [1, 1, 0.8]})
    ax = axes[0]
    cmap = plt.get_cmap("viridis")
    for k, ((p, _), c) in enumerate(zip(result.views, result.corners)):
        colour = "red" if p in out else cmap(k / max(1, len(result.views) - 1))
        ax.plot(c[:, 0], c[:, 1], ".", ms=3, color=colour)
    ax.set(xlim=(0, w), ylim=(h, 0), aspect="equal", xlabel="u, px", ylabel="v, px",
           title=f"coverage: {len(result.views)} views" + (f" ({len(out)} outliers, red)" if out else ""))
    ax.add_patch(plt.Rectangle((0, 0), w, h, fill=False, lw=1, color="k"))
    ax = axes[1]
    if result.corners:
        c = np.concatenate(result.corners)
        r = np.concatenate(result.residuals)
        mag = np.linalg.norm(r, axis=1)
        scale = 0.05 * max(w, h) / max(float(np.percentile(mag, 95)), 1e-9)
        ax.quiver(c[:, 0], c[:, 1], r[:, 0] * scale, r[:, 1] * scale, mag, angles="xy", scale_units="xy", scale=1,
                  cmap="magma", width=0.002)
        ax.set_title(f"residuals x{scale:.0f} (colour: px; RMS {result.rms:.3f} px)")
    ax.set(xlim=(0, w), ylim=(h, 0), aspect="equal", xlabel="u, px", ylabel="v, px")
    ax = axes[2]
    names = [p.name for p, _ in result.views]
    errs = [e for _, e in result.views]
    ax.barh(range(len(errs)), errs, color=["red" if p in out else "tab:blue" for p, _ in result.views])
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.invert_yaxis()
    ax.axvline(float(np.median(errs)) if errs else 0.0, color="k", lw=0.8, ls="--", label="median")
    ax.set(xlabel="RMS reprojection error, px", title="per view")
    ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"{result.camera.distortion_model} calibration, {result.pattern[0]}x{result.pattern[1]} board")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=110)
    plt.close(fig)
    return path
