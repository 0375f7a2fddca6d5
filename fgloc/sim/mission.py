"""A mission flown by the simulator: minimum-jerk legs between its waypoints (at rest at each),
the hold times as hovers, the heading held or following the path."""
from __future__ import annotations

import numpy as np

from fgloc.sim.trajectories import Path

#: the peak speed of a minimum-jerk leg of length D in T s is 1.875 D / T
MIN_JERK_PEAK = 1.875
#: s, the shortest leg
MIN_LEG_TIME = 1.0


def _min_jerk(s):
    """The quintic 10 s^3 - 15 s^4 + 6 s^5 and its first three derivatives by s (4, n)."""
    s = np.clip(s, 0.0, 1.0)
    return np.stack([10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4,
                     60 * s - 180 * s**2 + 120 * s**3, 60 - 360 * s + 360 * s**2])


def mission_path(mission, heading: str = "hold", heading_dir=(0.0, 1.0), start_hover: float = 2.0) -> Path:
    """The :class:`~fgloc.sim.trajectories.Path` of a :class:`fgloc.antenna.mission.Mission`:
    ``start_hover`` s at the first waypoint, then each leg a minimum-jerk move (duration
    1.875 D / speed, at least :data:`MIN_LEG_TIME`) followed by the waypoint's hold.
    ``heading``: ``hold`` (body x along ``heading_dir`` in L) or ``follow`` (along the velocity)."""
    P = np.asarray(mission.points_L, float)
    starts, durations = [], []
    t = float(start_hover + mission.hold[0])
    for i in range(1, len(P)):
        D = float(np.linalg.norm(P[i] - P[i - 1]))
        T = max(MIN_LEG_TIME, MIN_JERK_PEAK * D / float(mission.speed[i]))
        starts.append(t)
        durations.append(T)
        t += T + float(mission.hold[i])
    starts, durations = np.array(starts), np.array(durations)
    steps = P[1:] - P[:-1]

    def jets(tq):
        tq = np.atleast_1d(np.asarray(tq, float))
        out = np.zeros((4, len(tq), 3))
        out[0] = P[0]
        for t0, T, d in zip(starts, durations, steps):
            if not np.any(tq > t0):
                continue
            m = _min_jerk((tq - t0) / T)
            for order in range(4):
                out[order] += m[order][:, None] * d[None, :] / T**order
        return out

    if heading not in ("hold", "follow"):
        raise ValueError(f"heading: expected 'hold' or 'follow', got {heading!r}")
    u = np.asarray(heading_dir, float)
    u = u / np.linalg.norm(u)
    return Path(jets=jets, duration=float(t + 1.0), heading_mode="fixed" if heading == "hold" else "velocity",
                heading_dir=(float(u[0]), float(u[1])), heading_ref_speed=0.05, kind="mission")
