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

from gtsam.symbol_shorthand import D, K, L, M, O, S, T, X, Y

__all__ = ["X", "L", "Y", "O", "T", "OLA", "OFFSET", "LATENCY", "MISALIGNMENT", "READOUT", "LENS"]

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
