"""Smooth flight paths and the attitude that follows from them (thesis section 6.4).

A path is built from C3 primitives — the septic smoothstep ``S(s) = 35 s^4 - 84 s^5 + 70 s^6 -
20 s^7`` (its first three derivatives vanish at both ends), its integral (a speed ramp), sines
and products — and is evaluated as *jets*: value and first three time derivatives, exactly,
by the chain and Leibniz rules.  Position is therefore C3: velocity and acceleration have no
jumps and no kinks, so the attitude (which comes from the acceleration) never flips.

Attitude of a multi-rotor follows its acceleration (differential flatness): the thrust axis
z_B is along ``a_L + g e_Z``; the heading fixes x_B.  Only numpy here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from fgloc.sim.layouts import layout_extent

GRAVITY = 9.80665  # m/s^2

# --------------------------------------------------------------------------- jets
# A jet is an array of shape (4, n): value and d/dt, d2/dt2, d3/dt3 at n times.


def _smoothstep7(s):
    """S(s) and its first three derivatives (in s), clamped outside [0, 1]; shape (4, n)."""
    s = np.asarray(s, float)
    inside = (s > 0.0) & (s < 1.0)
    c = np.clip(s, 0.0, 1.0)
    v = 35 * c**4 - 84 * c**5 + 70 * c**6 - 20 * c**7
    d1 = np.where(inside, 140 * c**3 * (1 - c) ** 3, 0.0)
    d2 = np.where(inside, 420 * c**2 - 1680 * c**3 + 2100 * c**4 - 840 * c**5, 0.0)
    d3 = np.where(inside, 840 * c - 5040 * c**2 + 8400 * c**3 - 4200 * c**4, 0.0)
    return np.stack([v, d1, d2, d3])


def step_jet(t, t0: float, duration: float, height: float):
    """``height * S((t - t0) / duration)``: a C3 move from 0 to ``height``."""
    j = _smoothstep7((np.asarray(t, float) - t0) / duration)
    return height * j / (duration ** np.arange(4))[:, None]


def ramp_jet(t, t0: float, duration: float, speed_change: float):
    """Position whose velocity ramps C3-smoothly by ``speed_change`` over ``duration``
    starting at ``t0`` (the integral of :func:`step_jet`); zero before ``t0``."""
    t = np.asarray(t, float)
    s = (t - t0) / duration
    c = np.clip(s, 0.0, 1.0)
    integral = 7 * c**5 - 14 * c**6 + 10 * c**7 - 2.5 * c**8 + np.maximum(s - 1.0, 0.0)
    st = _smoothstep7(s)
    pos = speed_change * duration * integral
    return np.stack([pos, speed_change * st[0], speed_change * st[1] / duration,
                     speed_change * st[2] / duration**2])


def const_jet(t, value: float):
    n = np.size(t)
    out = np.zeros((4, n))
    out[0] = value
    return out


def compose_jet(f, g):
    """``f(g(t))`` from ``f`` = (f, df, d2f, d3f) evaluated at the values of the jet ``g``
    (Faa di Bruno to third order)."""
    g1, g2, g3 = g[1], g[2], g[3]
    return np.stack([f[0], f[1] * g1, f[2] * g1**2 + f[1] * g2,
                     f[3] * g1**3 + 3 * f[2] * g1 * g2 + f[1] * g3])


def smoothstep_of_jet(g, start: float, width: float):
    """``S((g - start) / width)`` for a jet ``g`` (e.g. a fade over distance, not time)."""
    f = _smoothstep7((g[0] - start) / width) / (width ** np.arange(4))[:, None]
    return compose_jet(f, g)


def sin_jet(phi):
    """sin of a jet (chain rule to third order)."""
    p0, p1, p2, p3 = phi
    s, c = np.sin(p0), np.cos(p0)
    return np.stack([s, c * p1, -s * p1**2 + c * p2, -c * p1**3 - 3 * s * p1 * p2 + c * p3])


def cos_jet(phi):
    """cos of a jet (chain rule to third order)."""
    p0, p1, p2, p3 = phi
    s, c = np.sin(p0), np.cos(p0)
    return np.stack([c, -s * p1, -c * p1**2 - s * p2, s * p1**3 - 3 * c * p1 * p2 - s * p3])


def mul_jet(f, g):
    """Product of two jets (Leibniz rule to third order)."""
    return np.stack([f[0] * g[0], f[1] * g[0] + f[0] * g[1],
                     f[2] * g[0] + 2 * f[1] * g[1] + f[0] * g[2],
                     f[3] * g[0] + 3 * f[2] * g[1] + 3 * f[1] * g[2] + f[0] * g[3]])


# --------------------------------------------------------------------------- paths
@dataclass(frozen=True)
class Path:
    """A smooth flight path in L.

    jets : callable t (n,) -> (4, n, 3): position (m), velocity (m/s), acceleration (m/s^2)
        and jerk (m/s^3) of the body origin in L.
    duration : seconds; the path is defined on [0, duration].
    heading_mode : ``velocity`` (body x along the horizontal velocity, regularised by
        ``heading_ref_speed`` m/s along ``heading_dir`` so the heading stays defined while
        hovering) or ``fixed`` (body x along ``heading_dir``).
    heading_dir : (2,) unit vector in the X_L/Y_L plane.
    """

    jets: Callable[[np.ndarray], np.ndarray]
    duration: float
    heading_mode: str
    heading_dir: tuple[float, float]
    heading_ref_speed: float = 0.05
    kind: str = ""

    def heading(self, v_L: np.ndarray) -> np.ndarray:
        """Heading angle (n,) of the body x axis from X_L about Z_L, radians."""
        u = np.asarray(self.heading_dir, float)
        if self.heading_mode == "fixed":
            return np.full(len(v_L), np.arctan2(u[1], u[0]))
        d = v_L[:, :2] + self.heading_ref_speed * u
        return np.arctan2(d[:, 1], d[:, 0])

    def state(self, t) -> "PathState":
        """Position, velocity, acceleration, jerk and R_L_B at times ``t`` (n,)."""
        t = np.atleast_1d(np.asarray(t, float))
        j = self.jets(t)
        psi = self.heading(j[1])
        return PathState(t=t, p_L=j[0], v_L=j[1], a_L=j[2], jerk_L=j[3],
                         R_L_B=attitude_from_acceleration(j[2], psi))


@dataclass(frozen=True)
class PathState:
    """Path quantities at n times: ``p_L, v_L, a_L, jerk_L`` (n, 3) in L and ``R_L_B`` (n, 3, 3)."""

    t: np.ndarray
    p_L: np.ndarray
    v_L: np.ndarray
    a_L: np.ndarray
    jerk_L: np.ndarray
    R_L_B: np.ndarray


def attitude_from_acceleration(a_L, heading):
    """R_L_B (n, 3, 3) of a multi-rotor flying with acceleration ``a_L`` (n, 3) and body-x
    heading ``heading`` (n,) rad from X_L: the thrust axis z_B is ``a_L + g e_Z``, x_B is the
    heading direction made orthogonal to z_B (differential flatness)."""
    a_L = np.asarray(a_L, float)
    z_b = a_L + np.array([0.0, 0.0, GRAVITY])
    z_b /= np.linalg.norm(z_b, axis=1, keepdims=True)
    h = np.stack([np.cos(heading), np.sin(heading), np.zeros_like(heading)], axis=1)
    y_b = np.cross(z_b, h)
    y_b /= np.linalg.norm(y_b, axis=1, keepdims=True)
    x_b = np.cross(y_b, z_b)
    return np.stack([x_b, y_b, z_b], axis=2)


def _stack_axes(x, y, z):
    return np.stack([x, y, z], axis=-1)


def snake_path(cfg, landmarks) -> Path:
    """Thesis section 6.4: climb to ``cfg.altitude``, then a weave along +Y_L over the layout
    (lateral amplitude ``cfg.amplitude``, ``cfg.wavelength`` along track) from ``cfg.margin``
    before the first landmark sheet to ``cfg.margin`` past the last, heading following the
    velocity; then ``cfg.tail_time`` of hover (no landmark in view: the filter's covariance
    grows, as in the thesis's Figure 6.8)."""
    lo, hi = layout_extent(landmarks)
    x_c = 0.5 * (lo[0] + hi[0])
    y_a, y_b = lo[1] - cfg.margin, hi[1] + cfg.margin
    distance = y_b - y_a
    V = cfg.speed
    Ta = min(cfg.accel_time, distance / V)           # ramps cover V*Ta of the distance
    t1 = 0.75 * cfg.climb_time                       # start forward before the climb ends
    t2 = t1 + Ta + (distance - V * Ta) / V
    t_end = t2 + Ta
    # The weave is a function of the along-track distance y, faded in and out over half a
    # wavelength of distance once at cruise speed: the heading is then the path's tangent and
    # yaw rates scale with the speed (no swing round while the speed ramps to zero).
    ramp_dist = 0.5 * V * Ta
    fade = min(0.5 * cfg.wavelength, max(0.5 * (distance - 2 * ramp_dist), 1e-6))
    y_in, y_out = y_a + ramp_dist, y_b - ramp_dist - fade
    k = 2.0 * np.pi / cfg.wavelength

    def jets(t):
        y = const_jet(t, y_a) + ramp_jet(t, t1, Ta, V) + ramp_jet(t, t2, Ta, -V)
        env = smoothstep_of_jet(y, y_in, fade) - smoothstep_of_jet(y, y_out, fade)
        phase = k * (y - const_jet(t, y_a))
        x = const_jet(t, x_c) + cfg.amplitude * mul_jet(env, sin_jet(phase))
        z = const_jet(t, cfg.start_altitude) + step_jet(t, 0.0, cfg.climb_time, cfg.altitude - cfg.start_altitude)
        return _stack_axes(x, y, z)

    return Path(jets=jets, duration=float(max(t_end, cfg.climb_time) + cfg.tail_time),
                heading_mode="velocity", heading_dir=(0.0, 1.0), heading_ref_speed=0.1 * V, kind="snake")


def lawnmower_path(cfg, landmarks) -> Path:
    """Parallel legs along Y_L (alternating direction), ``cfg.lane_spacing`` apart across
    the layout, each a C3 smoothstep (at rest at both ends) with peak speed ``cfg.speed``;
    after each leg (at rest) the lane change is a smoothstep in X_L.  Fixed heading along +Y_L
    (a survey multi-rotor does not turn round at each leg)."""
    lo, hi = layout_extent(landmarks)
    x_c = 0.5 * (lo[0] + hi[0])
    n_lanes = max(1, int(np.ceil((hi[0] - lo[0]) / cfg.lane_spacing)))
    lanes = x_c + (np.arange(n_lanes) - 0.5 * (n_lanes - 1)) * cfg.lane_spacing
    y_a, y_b = lo[1] - cfg.margin, hi[1] + cfg.margin
    D = y_b - y_a
    T_leg = 2.1875 * D / cfg.speed                     # max S' = 2.1875 at s = 1/2
    T_shift = max(cfg.accel_time, 2.1875 * cfg.lane_spacing / cfg.speed)
    t_legs = cfg.climb_time + np.arange(n_lanes) * (T_leg + T_shift)
    t_end = t_legs[-1] + T_leg

    def jets(t):
        y = const_jet(t, y_a)
        x = const_jet(t, lanes[0])
        for i, t0 in enumerate(t_legs):
            y = y + step_jet(t, t0, T_leg, D if i % 2 == 0 else -D)
            if i + 1 < n_lanes:
                x = x + step_jet(t, t0 + T_leg, T_shift, lanes[i + 1] - lanes[i])
        z = const_jet(t, cfg.start_altitude) + step_jet(t, 0.0, cfg.climb_time, cfg.altitude - cfg.start_altitude)
        return _stack_axes(x, y, z)

    return Path(jets=jets, duration=float(t_end + cfg.tail_time), heading_mode="fixed",
                heading_dir=(0.0, 1.0), kind="lawnmower")


def hover_path(cfg, landmarks) -> Path:
    """Climb over the layout centre and hold ``cfg.hover_time`` seconds while drifting on a
    circle of radius ``cfg.hover_radius`` (faded in and out), fixed heading along +Y_L."""
    lo, hi = layout_extent(landmarks)
    c = 0.5 * (lo + hi)
    t0 = cfg.climb_time
    Ta = min(cfg.accel_time, 0.5 * cfg.hover_time)
    w = cfg.speed / max(cfg.hover_radius, 1e-9) if cfg.hover_radius > 0 else 0.0
    w = min(w, 2.0 * np.pi / 10.0)                     # at most one turn per 10 s

    def jets(t):
        env = cfg.hover_radius * (step_jet(t, t0, Ta, 1.0) - step_jet(t, t0 + cfg.hover_time - Ta, Ta, 1.0))
        phase = np.zeros((4, np.size(t)))
        phase[0], phase[1] = w * (np.asarray(t, float) - t0), w
        x = const_jet(t, c[0]) + mul_jet(env, sin_jet(phase))
        y = const_jet(t, c[1]) + mul_jet(env, cos_jet(phase) - const_jet(t, 1.0))
        z = const_jet(t, cfg.start_altitude) + step_jet(t, 0.0, cfg.climb_time, cfg.altitude - cfg.start_altitude)
        return _stack_axes(x, y, z)

    return Path(jets=jets, duration=float(t0 + cfg.hover_time + cfg.tail_time), heading_mode="fixed",
                heading_dir=(0.0, 1.0), kind="hover")


def cross_path(cfg, landmarks) -> Path:
    """A cross scan: climb at the layout's near end, one leg along +Y_L through its centre
    (``cfg.margin`` before and past the sheets), a move to the layout's side at mid-length,
    then one leg along +X_L through the centre (``cfg.margin`` either side of the sheets);
    every move a C3 smoothstep at rest at both ends, peak speed ``cfg.speed``, fixed heading
    along +Y_L."""
    lo, hi = layout_extent(landmarks)
    c = 0.5 * (lo + hi)
    y_a, y_b = lo[1] - cfg.margin, hi[1] + cfg.margin
    x_a, x_b = lo[0] - cfg.margin, hi[0] + cfg.margin
    T1 = 2.1875 * (y_b - y_a) / cfg.speed              # max S' = 2.1875 at s = 1/2
    d2 = float(np.hypot(x_a - c[0], y_b - c[1]))
    T2 = max(cfg.accel_time, 2.1875 * d2 / cfg.speed)
    T3 = 2.1875 * (x_b - x_a) / cfg.speed
    t1 = cfg.climb_time
    t2, t3 = t1 + T1, t1 + T1 + T2

    def jets(t):
        y = const_jet(t, y_a) + step_jet(t, t1, T1, y_b - y_a) + step_jet(t, t2, T2, c[1] - y_b)
        x = const_jet(t, c[0]) + step_jet(t, t2, T2, x_a - c[0]) + step_jet(t, t3, T3, x_b - x_a)
        z = const_jet(t, cfg.start_altitude) + step_jet(t, 0.0, cfg.climb_time, cfg.altitude - cfg.start_altitude)
        return _stack_axes(x, y, z)

    return Path(jets=jets, duration=float(t3 + T3 + cfg.tail_time), heading_mode="fixed",
                heading_dir=(0.0, 1.0), kind="cross")


_KINDS = {"snake": snake_path, "lawnmower": lawnmower_path, "hover": hover_path, "cross": cross_path}


def make_path(cfg, landmarks) -> Path:
    """The :class:`Path` for a :class:`fgloc.sim.config.TrajectoryConfig` over ``landmarks``."""
    return _KINDS[cfg.kind](cfg, landmarks)
