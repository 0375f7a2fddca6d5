"""``fgloc plan scan``: a flight plan that samples the antenna's pattern, from antenna.yaml.

- ``cuts``: the E- and H-plane cuts, straight passes at constant height over the AUT's
  reference point: E along the AUT's x axis (its phi = 0 plane), H along its y axis
  (phi = 90 deg), each ``length`` m centred over the AUT, with ``hover`` s at both ends;
- ``raster``: lanes along the AUT's x axis ``spacing`` m apart over a ``length`` x
  ``length`` square centred over the AUT, flown back and forth.

The mission is written in WGS-84 (:mod:`fgloc.antenna.mission`) and checked for landmark
coverage along the flown path (the simulator's minimum-jerk legs and its attitude,
:func:`fgloc.plan.path_coverage`: at least ``min_visible`` sheets fully in view).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.antenna.files import Antenna
from fgloc.antenna.mission import Mission
from fgloc.errors import FglocError
from fgloc.frames import rot_z

CUTS = ("E", "H")


def cut_mission(antenna: Antenna, cuts=CUTS, length: float = 4.0, height: float = 2.5, speed: float = 0.5,
                hover: float = 3.0) -> Mission:
    """The waypoints of the cuts (see the module doc), in the order given."""
    for c in cuts:
        if c not in CUTS:
            raise FglocError(f"--cuts: unknown cut {c!r} (expected E, H or E,H)")
    R = rot_z(antenna.aut_yaw)
    o = np.asarray(antenna.aut_origin, float)
    pts = []
    for i, c in enumerate(cuts):
        u = R[:, 0] if c == "E" else R[:, 1]
        a, b = o - 0.5 * length * u, o + 0.5 * length * u
        ends = (a, b) if i % 2 == 0 else (b, a)
        pts += [p + np.array([0.0, 0.0, height]) for p in ends]
    return Mission(points_L=np.array(pts), hold=np.full(len(pts), float(hover)), speed=np.full(len(pts), float(speed)))


def raster_mission(antenna: Antenna, spacing: float, length: float = 4.0, height: float = 2.5, speed: float = 0.5,
                   hover: float = 3.0) -> Mission:
    """Lanes along the AUT's x axis, ``spacing`` apart, back and forth (module doc)."""
    if not (np.isfinite(spacing) and spacing > 0):
        raise FglocError(f"--raster: expected a spacing in metres > 0, got {spacing}")
    n = int(np.floor(length / spacing + 1e-9)) + 1
    if n > 1000:
        raise FglocError(f"--raster {spacing:g}: {n} lanes over {length:g} m; choose a larger spacing")
    R = rot_z(antenna.aut_yaw)
    o = np.asarray(antenna.aut_origin, float) + np.array([0.0, 0.0, height])
    offs = (np.arange(n) - 0.5 * (n - 1)) * spacing
    pts = []
    for i, y in enumerate(offs):
        xs = (-0.5 * length, 0.5 * length) if i % 2 == 0 else (0.5 * length, -0.5 * length)
        pts += [o + R @ np.array([x, y, 0.0]) for x in xs]
    hold = np.zeros(len(pts))
    hold[0] = hold[-1] = hover
    return Mission(points_L=np.array(pts), hold=hold, speed=np.full(len(pts), float(speed)))


@dataclass(frozen=True)
class ScanCheck:
    """Coverage along the flown scan: the path samples, the landmarks in view at each, the
    stretches below ``min_visible`` as (t0, t1, p0, p1), and the path's duration."""

    t: np.ndarray
    p_L: np.ndarray
    counts: np.ndarray
    min_visible: int
    gaps: list
    duration: float

    @property
    def share(self) -> float:
        return float(np.mean(self.counts >= self.min_visible))

    def lines(self) -> list[str]:
        out = [f"scan: {self.duration:.1f} s, {100 * self.share:.1f} % of the path with >= {self.min_visible} "
               f"landmarks fully in view"]
        for t0, t1, p0, p1 in self.gaps[:20]:
            out.append(f"scan: fewer than {self.min_visible} landmarks in view from t = {t0:.1f} to {t1:.1f} s, "
                       f"({p0[0]:.2f}, {p0[1]:.2f}, {p0[2]:.2f}) to ({p1[0]:.2f}, {p1[1]:.2f}, {p1[2]:.2f}) m in L")
        if len(self.gaps) > 20:
            out.append(f"scan: ... and {len(self.gaps) - 20} more stretches")
        return out


def check_scan(mission: Mission, landmarks, camera, plan_config=None, heading: str = "hold") -> ScanCheck:
    """Fly ``mission`` as the simulator does (:func:`fgloc.sim.mission.mission_path`) and
    count the landmarks fully in view along it (:func:`fgloc.plan.path_coverage`)."""
    from fgloc.plan import PlanConfig, path_coverage
    from fgloc.sim.mission import mission_path

    cfg = plan_config or PlanConfig()
    path = mission_path(mission, heading)
    t = np.arange(0.0, path.duration, cfg.path_step)
    st = path.state(t)
    cov = path_coverage(landmarks, camera, t, st.p_L, st.R_L_B, cfg)
    ok = cov.counts >= cfg.min_visible
    gaps, start = [], None
    for k in range(len(ok) + 1):
        bad = k < len(ok) and not ok[k]
        if bad and start is None:
            start = k
        elif not bad and start is not None:
            gaps.append((float(cov.t[start]), float(cov.t[k - 1]), cov.p_L[start], cov.p_L[k - 1]))
            start = None
    return ScanCheck(t=cov.t, p_L=cov.p_L, counts=cov.counts, min_visible=cfg.min_visible, gaps=gaps,
                     duration=float(path.duration))


def plot_scan(check: ScanCheck, landmarks, antenna: Antenna, path):
    """The scan's picture: the path coloured by the landmarks in view, the sheets, the AUT and
    its axes (PNG at ``path``)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fgloc.atomic import atomic_path

    fig, ax = plt.subplots(figsize=(7, 7))
    for lm in landmarks.landmarks:
        c = landmarks.corners_L(lm.id)
        ax.fill(c[[0, 2, 11, 9], 0], c[[0, 2, 11, 9], 1], color="0.3", alpha=0.6)
        ax.annotate(str(lm.id), lm.position[:2], fontsize=7)
    ok = check.counts >= check.min_visible
    ax.plot(check.p_L[:, 0], check.p_L[:, 1], "-", color="0.7", lw=1)
    ax.scatter(check.p_L[ok, 0], check.p_L[ok, 1], s=6, c="tab:green", label=f">= {check.min_visible} in view")
    ax.scatter(check.p_L[~ok, 0], check.p_L[~ok, 1], s=10, c="tab:red", label=f"< {check.min_visible} in view")
    o = np.asarray(antenna.aut_origin, float)
    R = rot_z(antenna.aut_yaw)
    ax.plot(o[0], o[1], "k*", ms=14, label="AUT")
    for k, name in ((0, "x"), (1, "y")):
        ax.annotate("", o[:2] + 0.6 * R[:2, k], o[:2], arrowprops={"arrowstyle": "->"})
        ax.annotate(f"AUT {name}", o[:2] + 0.65 * R[:2, k], fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("X_L (m)")
    ax.set_ylabel("Y_L (m)")
    ax.set_title(f"scan: {100 * check.share:.0f} % of the path with >= {check.min_visible} landmarks in view")
    ax.legend(loc="best", fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path
