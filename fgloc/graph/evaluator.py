"""The smoother's factors, kept as arrays per kind and evaluated all at once.

A graph of ten thousand ``gtsam.CustomFactor`` objects is slow when every factor calls numpy
on its own: the interpreter, not the maths, dominates.  :class:`FactorSet` holds the data of
every attitude prior, velocity-between and landmark factor in arrays; :meth:`FactorSet.prepare`
evaluates every residual and Jacobian of the graph at one ``gtsam.Values`` with the vectorised
residual functions of :mod:`fgloc.graph.factors`, and the factors it made answer from that
evaluation *only when they are handed that very Values object* (``values is prepared``, which
holds for GTSAM's ``linearize`` / ``error`` / ``Marginals`` called with it).  Handed any other
Values — iSAM2, a copy, a test — each factor evaluates itself with the same functions.  So the
factors are correct for whatever values they are given; the preparation only saves time.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import gtsam
import numpy as np

from fgloc.frames import rot_z, so3_exp
from fgloc import camera as camera_model
from fgloc.graph import factors as F
from fgloc.graph.keys import SINGLE, GraphKeys


@dataclass
class Variables:
    """Which calibration variables the graph has and the fixed values of the others.

    offset0 : s, the time offset used when ``OFFSET`` is not a variable (and the start
    value when it is); latency0, readout0 : s, likewise for the latency and the readout
    time; misalignment0 (3, 3) the misalignment when it is not a variable."""

    offset: bool = False
    latency: bool = False
    misalignment: bool = False
    readout: bool = False
    intrinsics: bool = False
    misalignment0: np.ndarray = field(default_factory=lambda: np.eye(3))
    offset0: float = 0.0
    latency0: float = 0.0
    readout0: float = 0.0
    landmark_keys: dict[int, int] = field(default_factory=dict)
    yaw_keys: dict[int, int] = field(default_factory=dict)


@dataclass
class AttitudeRows:
    """Attitude priors: frame index k (m,), frame time t (m,, camera clock), A0 (m, 3, 3) the
    autopilot's A at ``t + offset0``, omega0 (m, 3) its FLU body rate there, smoothed."""

    k: np.ndarray
    t: np.ndarray
    A0: np.ndarray
    omega0: np.ndarray


@dataclass
class VelocityRows:
    """Velocity-between factors from frame ``prev`` to ``cur`` (m,), times t_prev, t_cur, the
    telemetry displacement delta0 (m, 3) at ``offset0 + latency0`` and rate0 (m, 3) its
    derivative by a shift, from the smoothed velocity."""

    prev: np.ndarray
    cur: np.ndarray
    t_prev: np.ndarray
    t_cur: np.ndarray
    delta0: np.ndarray
    rate0: np.ndarray | None = None


@dataclass
class LandmarkRows:
    """Landmark factors (see :func:`fgloc.graph.factors.landmark_error`): frame k (m,), the
    neighbour frames ``n`` (m, J) and ``h`` (m, J) seconds from frame k to each (signed; 0:
    none), row_fraction (m, c), omega_B (m, 3) the body rate from the telemetry or None (from
    the neighbour poses), landmark_id (m,), p_landmark
    (m, 3) nominal corner 0, offsets_L (m, c, 3) at the nominal yaws ``yaw0`` (m,) of the
    points ``points_own`` (c, 3) in the landmark's own axes, z (m, 3) or (m, c, 2)."""

    kind: str
    k: np.ndarray
    n: np.ndarray
    h: np.ndarray
    row_fraction: np.ndarray
    omega_B: np.ndarray | None
    landmark_id: np.ndarray
    p_landmark: np.ndarray
    offsets_L: np.ndarray
    z: np.ndarray
    rolling_shutter: bool
    yaw0: np.ndarray | None = None
    points_own: np.ndarray | None = None


class FactorSet:
    """The factors of one smoother problem as arrays, and the CustomFactors made from them.

    ``track`` is the :class:`fgloc.align.TelemetryTrack` (needed when the time offset or the
    latency is a variable), ``R_bc``, ``t_bc`` the nominal mounting, ``camera`` what
    :func:`fgloc.graph.factors.landmark_error` projects corners with.
    """

    def __init__(self, variables: Variables, track, attitude: AttitudeRows, velocity: VelocityRows,
                 landmarks: LandmarkRows, R_bc, t_bc, camera=None, keys: GraphKeys = SINGLE):
        self.var = variables
        self.keys = keys
        self.track = track
        self.att = attitude
        self.vel = velocity
        self.lm = landmarks
        self.R_bc = np.asarray(R_bc, float)
        self.t_bc = np.asarray(t_bc, float)
        self.camera = camera
        self._values = None
        self._eval = None
        self._weights = None

    @property
    def _slots(self) -> frozenset:
        """The landmark Jacobians some factor uses (:func:`factors.landmark_error` ``slots``)."""
        v = self.var
        names = {"pose"}
        if self.lm.rolling_shutter:
            names |= set(F.NEIGHBOUR_SLOTS[:self.lm.n.shape[1]])
        for name, on in (("misalignment", v.misalignment), ("landmark", bool(v.landmark_keys)),
                         ("landmark_yaw", bool(v.yaw_keys)), ("readout", v.readout)):
            if on:
                names.add(name)
        return frozenset(names)

    # ------------------------------------------------------------------ reading the variables
    def _scalars(self, values):
        v = self.var
        ks = self.keys
        o = float(values.atVector(ks.ola)[0])
        T = float(values.atVector(ks.offset)[0]) if v.offset else v.offset0
        lat = float(values.atVector(ks.latency)[0]) if v.latency else 0.0
        Mis = values.atRot3(ks.misalignment).matrix() if v.misalignment else v.misalignment0
        ro = float(values.atVector(ks.readout)[0]) if v.readout else v.readout0
        return o, T, lat, Mis, ro

    def _camera(self, values):
        if self.var.intrinsics:
            return camera_model.with_intrinsics(self.camera, values.atVector(self.keys.lens))
        return self.camera

    def _offsets(self, values, rows):
        lm = self.lm
        keys = self.var.yaw_keys
        if not keys:
            return lm.offsets_L[rows]
        yaw = lm.yaw0[rows].copy()
        for i, lid in enumerate(lm.landmark_id[rows]):
            key = keys.get(int(lid))
            if key is not None:
                yaw[i] = values.atVector(key)[0]
        return np.einsum("mij,cj->mci", rot_z(yaw), lm.points_own)

    def _landmark_positions(self, values, rows):
        p = self.lm.p_landmark[rows].copy()
        keys = self.var.landmark_keys
        if keys:
            for i, lid in enumerate(self.lm.landmark_id[rows]):
                key = keys.get(int(lid))
                if key is not None:
                    p[i] = values.atPoint3(key)
        return p

    # ------------------------------------------------------------------ evaluation
    # A time shift d of the telemetry moves the autopilot attitude by its body rate and the
    # velocity integral by the velocity change over the interval.  Both are taken from the
    # telemetry smoothed over a window (AttitudeRows.omega0, VelocityRows.rate0): from the raw
    # samples, the noise between two samples would pose as motion and make the shift look
    # observable on a flight that does not show it.  The shift enters linearised about the
    # start (offset0, latency0), which the coarse search puts within a few tens of ms.
    def _attitude(self, R, rows, o, T):
        a = self.att
        if self.var.offset:
            d = T - self.var.offset0
            A = a.A0[rows] @ so3_exp(d * a.omega0[rows])                # A(t + T) = A(t + T0) Exp(omega d)
            return F.attitude_error(R, o, A, a.omega0[rows])
        return F.attitude_error(R, o, a.A0[rows])

    def _velocity(self, pa, Ra, pb, Rb, rows, o, T, lat):
        vr = self.vel
        if self.var.offset or self.var.latency:
            d = T + lat - self.var.offset0 - self.var.latency0
            rate = vr.rate0[rows]
            return F.velocity_error(pa, Ra, pb, Rb, o, vr.delta0[rows] + d * rate, rate)
        return F.velocity_error(pa, Ra, pb, Rb, o, vr.delta0[rows])

    def _shutter_weights(self, ro: float, rows):
        """The rolling shutter's weights of ``rows``, kept for the last readout time (a
        constant unless the readout is a variable)."""
        lm = self.lm
        if self._weights is None or self._weights[0] != ro:
            self._weights = (ro, *F.shutter_weights(lm.h, ro * lm.row_fraction))
        return self._weights[1][rows], self._weights[2][rows]

    def _landmark(self, Rk, pk, Rn, pn, rows, p_lm, offsets, Mis, ro, camera, jacobians=True):
        lm = self.lm
        return F.landmark_error(lm.kind, Rk, pk, pn, Rn, lm.h[rows], lm.row_fraction[rows], ro,
                                None if lm.omega_B is None else lm.omega_B[rows], p_lm, offsets, Mis,
                                self.R_bc, self.t_bc, lm.z[rows], camera, jacobians, self.var.intrinsics,
                                self._slots, self._shutter_weights(ro, rows))

    def evaluate(self, values, jacobians: bool = True) -> dict:
        """Every residual and Jacobian at ``values`` (all poses X(0..n-1) present); with
        ``jacobians=False`` the landmark factors' residuals only (their Jacobians None)."""
        n = int(max(self.att.k.max(initial=-1), self.lm.k.max(initial=-1)) + 1)
        P = gtsam.utilities.extractPose3(values)
        if len(P) != n:
            raise ValueError(f"FactorSet.evaluate: expected {n} poses in the values, got {len(P)}")
        R_all = P[:, :9].reshape(-1, 3, 3)
        p_all = P[:, 9:]
        o, T, lat, Mis, ro = self._scalars(values)
        out = {}
        a = self.att
        out["att"] = self._attitude(R_all[a.k], np.arange(len(a.k)), o, T)
        vr = self.vel
        out["vel"] = self._velocity(p_all[vr.prev], R_all[vr.prev], p_all[vr.cur], R_all[vr.cur],
                                    np.arange(len(vr.prev)), o, T, lat)
        lm = self.lm
        rows = np.arange(len(lm.k))
        if len(rows):
            out["lm"] = self._landmark(R_all[lm.k], p_all[lm.k], R_all[lm.n], p_all[lm.n],
                                       rows, self._landmark_positions(values, rows), self._offsets(values, rows), Mis,
                                       ro, self._camera(values), jacobians)
        return out

    def landmark_residuals(self, values) -> np.ndarray:
        """Unwhitened landmark residuals (m, d) at ``values`` (prepared or not)."""
        if self.holds(values):
            return self._eval["lm"][0]
        return self.evaluate(values, jacobians=False)["lm"][0]

    def prepare(self, values, jacobians: bool = True) -> None:
        """Evaluate everything at ``values``; the factors then answer from it for that object
        (``jacobians=False``: for an error evaluation; a landmark factor asked for its
        Jacobians then computes itself)."""
        self._eval = self.evaluate(values, jacobians)
        self._values = values

    def holds(self, values) -> bool:
        return self._values is not None and values is self._values

    def release(self) -> None:
        self._values = None
        self._eval = None

    # ------------------------------------------------------------------ one factor at a time
    def _pose(self, values, k):
        pose = values.atPose3(self.keys.pose(k))
        return pose.rotation().matrix()[None], pose.translation()[None]

    def _attitude_row(self, values, i):
        R, _ = self._pose(values, self.att.k[i])
        o, T, _, _, _ = self._scalars(values)
        return self._attitude(R, np.array([i]), o, T)

    def _velocity_row(self, values, i):
        Ra, pa = self._pose(values, self.vel.prev[i])
        Rb, pb = self._pose(values, self.vel.cur[i])
        o, T, lat, _, _ = self._scalars(values)
        return self._velocity(pa, Ra, pb, Rb, np.array([i]), o, T, lat)

    def landmark_row(self, values, i):
        lm = self.lm
        Rk, pk = self._pose(values, lm.k[i])
        if lm.rolling_shutter:
            poses = [self._pose(values, j) for j in lm.n[i]]
            Rn, pn = np.stack([r for r, _ in poses], 1), np.stack([q for _, q in poses], 1)
        else:
            Rn, pn = np.repeat(Rk[:, None], lm.n.shape[1], 1), np.repeat(pk[:, None], lm.n.shape[1], 1)
        _, _, _, Mis, ro = self._scalars(values)
        rows = np.array([i])
        return self._landmark(Rk, pk, Rn, pn, rows, self._landmark_positions(values, rows),
                              self._offsets(values, rows), Mis, ro, self._camera(values))

    # ------------------------------------------------------------------ the CustomFactors
    def attitude_factor(self, i: int, noise):
        ks = self.keys
        keys = [ks.pose(self.att.k[i]), ks.ola] + ([ks.offset] if self.var.offset else [])

        def error_func(this, values, H):
            if self.holds(values):
                e, Hp, Ho, Ht = (None if x is None else x[i] for x in self._eval["att"])
            else:
                e, Hp, Ho, Ht = (None if x is None else x[0] for x in self._attitude_row(values, i))
            if H is not None:
                H[0], H[1] = Hp, Ho
                if self.var.offset:
                    H[2] = Ht
            return e

        return gtsam.CustomFactor(noise, keys, error_func)

    def velocity_factor(self, i: int, noise):
        shifted = self.var.offset or self.var.latency
        ks = self.keys
        keys = [ks.pose(self.vel.prev[i]), ks.pose(self.vel.cur[i]), ks.ola]
        keys += ([ks.offset] if self.var.offset else []) + ([ks.latency] if self.var.latency else [])

        def error_func(this, values, H):
            if self.holds(values):
                e, Ha, Hb, Ho, Ht = (None if x is None else x[i] for x in self._eval["vel"])
            else:
                e, Ha, Hb, Ho, Ht = (None if x is None else x[0] for x in self._velocity_row(values, i))
            if H is not None:
                H[0], H[1], H[2] = Ha, Hb, Ho
                j = 3
                if shifted:
                    if self.var.offset:
                        H[j] = Ht
                        j += 1
                    if self.var.latency:
                        H[j] = Ht
            return e

        return gtsam.CustomFactor(noise, keys, error_func)

    def landmark_keys(self, i: int) -> list[tuple[int, tuple[str, ...]]]:
        """(key, Jacobian slots summed into it) of landmark factor i, keys unique."""
        lm = self.lm
        ks = self.keys
        slots: dict[int, list[str]] = {ks.pose(lm.k[i]): ["pose"]}
        if lm.rolling_shutter:
            for name, j in zip(F.NEIGHBOUR_SLOTS, lm.n[i]):
                slots.setdefault(ks.pose(j), []).append(name)
        if self.var.misalignment:
            slots[ks.misalignment] = ["misalignment"]
        key = self.var.landmark_keys.get(int(lm.landmark_id[i]))
        if key is not None:
            slots[key] = ["landmark"]
        key = self.var.yaw_keys.get(int(lm.landmark_id[i]))
        if key is not None:
            slots[key] = ["landmark_yaw"]
        if self.var.readout:
            slots[ks.readout] = ["readout"]
        if self.var.intrinsics:
            slots[ks.lens] = ["intrinsics"]
        return [(key, tuple(v)) for key, v in slots.items()]

    def landmark_factor(self, i: int, noise):
        layout = self.landmark_keys(i)
        slots = [names for _, names in layout]

        def error_func(this, values, H):
            if self.holds(values) and (H is None or self._eval["lm"][1] is not None):
                e_all, J = self._eval["lm"]
                e, r = e_all[i], i
            else:
                e_all, J = self.landmark_row(values, i)
                e, r = e_all[0], 0
            if H is not None:
                for j, names in enumerate(slots):
                    block = getattr(J, names[0])[r]
                    for name in names[1:]:                  # one pose in two slots (a flight's ends)
                        block = block + getattr(J, name)[r]
                    H[j] = block
            return e

        return gtsam.CustomFactor(noise, [key for key, _ in layout], error_func)
