"""Variable keys of the smoother's graph, from one place (``gtsam.symbol_shorthand``).

``X(k)``: body pose wTb (R_L_B, p_L) of the k-th estimated frame, a ``gtsam.Pose3``;
``L(j)``: corner 0 of landmark id j in L, a ``gtsam.Point3`` (landmark refinement only);
``Y(j)``: the yaw of landmark id j about Z_L, a 1-vector (rad; refinement, corners model);
``O(0)``: the landmark alignment angle O_LA, a 1-vector (rad);
``T(0)``: the camera - telemetry time offset, a 1-vector (s);
``D(0)``: the GPS velocity latency apart from the attitude, a 1-vector (s);
``M(0)``: the camera misalignment, a ``gtsam.Rot3`` (spec section 5);
``S(0)``: the rolling shutter's readout time, a 1-vector (s);
``K(0)``: the lens, [fx, fy, cx, cy, k1, k2, p1, p2] (``fgloc.camera.INTRINSICS``), an 8-vector.
"""
from __future__ import annotations

from dataclasses import dataclass

from gtsam import symbol
from gtsam.symbol_shorthand import D, K, L, M, O, S, T, X, Y

__all__ = ["X", "L", "Y", "O", "T", "OLA", "OFFSET", "LATENCY", "MISALIGNMENT", "READOUT", "LENS", "GraphKeys", "SINGLE"]

#: The single O_LA variable.
OLA = O(0)
#: The single time-offset variable.
OFFSET = T(0)
#: The velocity latency variable.
LATENCY = D(0)
#: The camera misalignment variable.
MISALIGNMENT = M(0)
#: The readout-time variable.
READOUT = S(0)
#: The lens intrinsics variable.
LENS = K(0)


#: Key-index stride between flights (poses X(flight * FLIGHT_STRIDE + k)) and between sites
#: (landmarks L(site * SITE_STRIDE + id)) of a graph holding several flights.
FLIGHT_STRIDE = 10**9
SITE_STRIDE = 10**6


@dataclass(frozen=True)
class GraphKeys:
    """The keys of one flight's variables in a graph that may hold several flights.

    ``flight`` namespaces the flight's own variables (poses, O_LA, time offset, latency,
    misalignment); ``site`` the landmark map's (``L``, ``Y``: flights over one site share
    them); ``drone`` the camera's (lens ``K``, readout ``S``: flights of one drone share
    them).  All zero (the default) gives the single-flight keys above."""

    flight: int = 0
    site: int = 0
    drone: int = 0

    def pose(self, k: int) -> int:
        return X(self.flight * FLIGHT_STRIDE + int(k))

    @property
    def ola(self) -> int:
        return O(self.flight)

    @property
    def offset(self) -> int:
        return T(self.flight)

    @property
    def latency(self) -> int:
        return D(self.flight)

    @property
    def misalignment(self) -> int:
        return M(self.flight)

    @property
    def readout(self) -> int:
        return S(self.drone)

    @property
    def lens(self) -> int:
        return K(self.drone)

    def landmark(self, landmark_id: int) -> int:
        return L(self.site * SITE_STRIDE + int(landmark_id))

    def yaw(self, landmark_id: int) -> int:
        return Y(self.site * SITE_STRIDE + int(landmark_id))

    @property
    def mount_mean(self) -> int:
        """The drone's mean camera misalignment over its flights (a rotation vector; campaigns)."""
        return symbol("n", self.drone)

    def shared(self) -> tuple[int, ...]:
        """The drone's keys (the landmark keys depend on the ids seen)."""
        return (self.lens, self.readout)


#: The single-flight keys.
SINGLE = GraphKeys()
