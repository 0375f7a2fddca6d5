"""A layout sheet of a landmarks.yaml: every sheet drawn to scale in the L frame, with its id
and position.  A plot, so matplotlib (Agg) lives here.

Each landmark is drawn from :func:`fgloc.vision.artwork.design` (board squares and ID
circles, so the sheet's orientation is visible), placed by its ``position`` (corner 0, marked
red) and ``yaw``; axes in metres with equal aspect, so distances can be measured off the
page, plus a 1 m scale bar.  ``page="A4"`` or ``"A3"`` makes the figure that paper size
(portrait or landscape, whichever fits the layout better) for printing.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fgloc.atomic import atomic_path
from fgloc.flightdata import LandmarkMap
from fgloc.frames import rot_z
from fgloc.vision import artwork


def _to_L(xy_own: np.ndarray, yaw: float, position) -> np.ndarray:
    R = rot_z(yaw)[:2, :2]
    return np.asarray(xy_own, float) @ R.T + np.asarray(position, float)[:2]


#: Paper sizes, portrait width x height in inches (ISO 216).
PAGES = {"A4": (210.0 / 25.4, 297.0 / 25.4), "A3": (297.0 / 25.4, 420.0 / 25.4)}


def layout_figure(landmarks: LandmarkMap, title: str | None = None, page: str | None = None):
    """The matplotlib Figure of the layout (Agg; caller saves or closes it); ``page`` "A4" or
    "A3" sizes it to that paper."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    s = landmarks.square_size
    k = s * 1000.0 / artwork.SQUARE_MM           # printed scale of the design
    outlines = [_to_L(artwork.sheet_outline_own(s), lm.yaw, lm.position) for lm in landmarks.landmarks]
    allpts = np.concatenate(outlines) if outlines else np.zeros((1, 2))
    lo, hi = allpts.min(0) - 0.3, allpts.max(0) + 0.3
    span = hi - lo
    if page is not None:
        if page not in PAGES:
            raise ValueError(f"page: expected one of {', '.join(PAGES)}, got {page!r}")
        pw, ph = PAGES[page]
        width_in, height_in = (pw, ph) if span[1] >= span[0] else (ph, pw)
    else:
        width_in = 8.0
        height_in = float(np.clip(width_in * span[1] / span[0], 4.0, 30.0))
    fig = Figure(figsize=(width_in, height_in))
    ax = fig.add_subplot(1, 1, 1)
    t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    for lm, outline in zip(landmarks.landmarks, outlines):
        ax.add_patch(Polygon(outline, closed=True, facecolor="white", edgecolor="0.3", linewidth=0.6))
        art = artwork.design(lm.id) if 0 <= lm.id < 2 ** artwork.ID_BITS else None
        if art is not None:
            for x, y, w, h in art.black_squares:
                sq = np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]])
                ax.add_patch(Polygon(_to_L(artwork.sheet_to_own(sq, s), lm.yaw, lm.position), closed=True,
                                     facecolor="black", edgecolor="none"))
            for c in art.circles:
                for r, fc in ((c.r_outer, "black"), (c.r_inner, "white")):
                    if r <= 0:
                        continue
                    ring = np.c_[c.cx + r * np.cos(t), c.cy + r * np.sin(t)]
                    ax.add_patch(Polygon(_to_L(artwork.sheet_to_own(ring, s), lm.yaw, lm.position), closed=True,
                                         facecolor=fc, edgecolor="none"))
        p = np.asarray(lm.position, float)
        ax.plot(p[0], p[1], "o", color="red", markersize=3)
        centre = outline.mean(0)
        ax.annotate(f"id {lm.id}\n({p[0]:.2f}, {p[1]:.2f})", xy=(p[0], p[1]), xytext=(centre[0] + 0.2 * k + 0.2, centre[1]),
                    fontsize=7, color="tab:red", va="center")
    ax.set_aspect("equal")
    ax.set_xlim(lo[0], hi[0] + 0.4)
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("X_L (m)")
    ax.set_ylabel("Y_L (m)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    bar_y = lo[1] + 0.1
    ax.plot([lo[0] + 0.1, lo[0] + 1.1], [bar_y, bar_y], color="tab:blue", linewidth=2)
    ax.text(lo[0] + 0.6, bar_y + 0.05, "1 m", color="tab:blue", ha="center", fontsize=7)
    ax.set_title(title or f"{len(landmarks.landmarks)} landmarks, {s * 1000:g} mm squares (red: corner 0 = position)",
                 fontsize=9)
    fig.tight_layout()
    return fig


def write_layout_sheet(landmarks: LandmarkMap, out_dir, stem: str = "layout", title: str | None = None,
                       dpi: int = 150, page: str | None = None) -> list[Path]:
    """Write ``<stem>.png`` and ``<stem>.pdf`` of :func:`layout_figure` into ``out_dir``
    atomically (on ``page`` paper when given); returns both paths."""
    out_dir = Path(out_dir)
    fig = layout_figure(landmarks, title, page)
    paths = []
    for ext in ("png", "pdf"):
        path = out_dir / f"{stem}.{ext}"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=ext, dpi=dpi)
        paths.append(path)
    return paths
