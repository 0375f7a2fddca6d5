"""A flight folder written the way *another tool* would write it — by hand, not by fgloc.

``write_foreign_flight(root)`` writes a small but realistic flight over the thesis layout
(spec section 3) with plain f-strings and numpy only: no fgloc writer, no fgloc geometry.
It exercises what the spec allows and fgloc's own writers never produce:

- YAML in block style, keys in another order, integer-looking numbers (``0``, ``1296``),
  landmarks with ``yaw`` omitted, a ``notes`` field in flight.yaml;
- telemetry.csv with the columns in another order, an unknown extra column
  (``battery_v``), the optional ``heading`` column, CRLF line endings, %g-formatted numbers
  (``10`` for 10.0 s);
- frames.csv starting at frame 100 and without a final newline; no images/ folder
  (detections.csv present, so the spec allows that);
- detections.csv with fixed-precision numbers and the 24 optional corner columns;
- groundtruth.csv with the orientation quaternion at every frame.

Geometry: the body flies at constant velocity ``v_L`` at ~2.5 m over the two landmark columns
with small constant roll/pitch and a slowly turning yaw; the camera is the thesis Raspicam
(2592 x 1944, f = 3.6 mm / 1.4 um) in the thesis mounting.  A landmark is written only when
its 12 inner corners all project inside the image; corner pixels and corner-0 positions in C
are computed exactly (noise-free) from the known pose, so an estimator can run on the folder
and should recover ``truth`` closely.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

SQUARE = 0.07
WIDTH, HEIGHT = 2592, 1944
FOCAL = 3.6e-3 / 1.4e-6                      # pixels
CX, CY = WIDTH / 2.0, HEIGHT / 2.0
R_BODY_CAMERA = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _quat_xyzw(R):
    """Unit quaternion (qx, qy, qz, qw) of a rotation with trace > -0.5 (true here)."""
    w = 0.5 * np.sqrt(1.0 + np.trace(R))
    return np.array([(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                     (R[1, 0] - R[0, 1]) / (4 * w), w])


def thesis_layout():
    """{id: corner-0 position in L} of the thesis layout (spec section 3)."""
    out = {}
    for i in range(15):
        k = i // 2
        out[i] = np.array([0.0, float(k), 0.0]) if i % 2 == 0 else np.array([1.0, k + 0.5, 0.0])
    return out


def _pose(t, t0, o_la, v_L):
    """Body position in L, autopilot (roll, pitch, yaw) and R_L_B at time t."""
    s = t - t0
    p_L = np.array([0.57, 0.3, 2.5]) + s * v_L
    roll, pitch = 0.02, -0.03
    yaw_ned = -o_la + 0.05 + 0.01 * s        # body x roughly along +Y_L
    R_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    R_NED_FRD = _rz(yaw_ned) @ _ry(pitch) @ _rx(roll)
    R_L_B = _rz(o_la).T @ R_ENU_NED @ R_NED_FRD @ np.diag([1.0, -1.0, -1.0])
    return p_L, np.array([roll, pitch, yaw_ned]), R_L_B


def _crlf(lines):
    return "\r\n".join(lines) + "\r\n"


def write_foreign_flight(root, n_frames: int = 20, *, o_la: float = 0.3, frame_rate: float = 5.0,
                         telemetry_rate: float = 10.0, corners: bool = True, groundtruth: bool = True,
                         time_offset: float = 0.0) -> dict:
    """Write the folder ``root`` (created) and return the truth used to make it.

    Parameters
    ----------
    root : path of the flight folder
    n_frames : number of camera frames (at ``frame_rate`` Hz, starting at t = 10 s)
    o_la : landmark alignment angle, radians
    telemetry_rate : Hz, telemetry rows at their own times (not aligned to frames),
        covering the frames with 0.5 s to spare
    corners : write the 24 corner columns of detections.csv
    groundtruth : write groundtruth.csv
    time_offset : seconds written to flight.yaml; telemetry is stamped on its own clock,
        ``t_telemetry = t_camera + time_offset``

    Returns
    -------
    dict with ``t`` (n_frames,) camera times, ``p_L`` (n_frames, 3), ``R_L_B``
    (n_frames, 3, 3), ``o_la``, ``v_L`` (3,), ``frame`` (n_frames,) indices and
    ``n_detections``.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    v_L = np.array([0.02, 0.25, 0.0])
    t0 = 10.0
    layout = thesis_layout()

    (root / "camera.yaml").write_text(
        "# Raspicam v1.3, thesis section 3.3.3\n"
        "R_body_camera:\n  - [0, 1, 0]\n  - [1, 0, 0]\n  - [0, 0, -1]\n"
        f"K:\n  - [{FOCAL!r}, 0, {CX:.0f}]\n  - [0, {FOCAL!r}, {CY:.0f}]\n  - [0, 0, 1]\n"
        "dist: [0, 0, 0, 0, 0]\n"
        f"image_size: [{WIDTH}, {HEIGHT}]\n"
        "t_body_camera: [0, 0, 0]\n"
        "pixel_sigma: 0.5\n", encoding="utf-8")

    lm_lines = ["# thesis layout, Figure 7.1", "id_bits: 4", "squares: [4, 5]", "square_size: 0.07",
                "landmarks:"]
    for i, p in layout.items():
        lm_lines += [f"  - id: {i}", f"    position: [{p[0]:g}, {p[1]:g}, {p[2]:g}]"]
        if i % 3 == 0:
            lm_lines.append("    yaw: 0")
    (root / "landmarks.yaml").write_text("\n".join(lm_lines) + "\n", encoding="utf-8")

    (root / "flight.yaml").write_text(
        "name: foreign-hover\nnotes: written by hand by tests/foreign_flight.py\n"
        f"time_offset: {time_offset!r}\n", encoding="utf-8")

    # telemetry: own clock and rate, reordered columns, an unknown column, CRLF endings
    t_tel = np.arange(t0 - 0.5, t0 + (n_frames - 1) / frame_rate + 0.5 + 1e-9, 1.0 / telemetry_rate) + 0.013
    tel = ["t,roll,pitch,yaw,vn,ve,vd,heading,battery_v"]
    for tt in t_tel:
        _, rpy, _ = _pose(tt - time_offset, t0, o_la, v_L)
        v_ENU = _rz(o_la) @ v_L
        vn, ve, vd = v_ENU[1], v_ENU[0], -v_ENU[2]
        heading = rpy[2] % (2 * np.pi)
        tel.append(f"{tt:.6f},{rpy[0]:.9f},{rpy[1]:.9f},{rpy[2]:.9f},{vn:.9f},{ve:.9f},{vd:g},"
                   f"{heading:.9f},{12.6 - 0.001 * (tt - t0):.3f}")
    (root / "telemetry.csv").write_bytes(_crlf(tel).encode("utf-8"))

    t_frames = t0 + np.arange(n_frames) / frame_rate
    frame_ids = 100 + np.arange(n_frames)
    fr = ["frame,t,file"] + [f"{f},{t:g},img_{f:05d}.jpg" for f, t in zip(frame_ids, t_frames)]
    (root / "frames.csv").write_text("\n".join(fr), encoding="utf-8")   # no final newline

    own = np.array([[c * SQUARE, r * SQUARE, 0.0] for r in range(4) for c in range(3)])
    head = "frame,t,landmark_id,x_c,y_c,z_c"
    if corners:
        head += "," + ",".join(f"u{k},v{k}" for k in range(12))
    det, gt = [head], ["t,x,y,z,qx,qy,qz,qw"]
    P, RR = [], []
    for f, t in zip(frame_ids, t_frames):
        p_L, _, R_L_B = _pose(t, t0, o_la, v_L)
        P.append(p_L)
        RR.append(R_L_B)
        q = _quat_xyzw(R_L_B)
        gt.append(f"{t:g},{p_L[0]:.9f},{p_L[1]:.9f},{p_L[2]:.9f},{q[0]:.9f},{q[1]:.9f},{q[2]:.9f},{q[3]:.9f}")
        for i, pos in layout.items():
            pts_L = own + pos                                    # yaw 0 for every landmark
            pts_C = (R_BODY_CAMERA.T @ (R_L_B.T @ (pts_L - p_L).T)).T
            if np.any(pts_C[:, 2] <= 0):
                continue
            u = FOCAL * pts_C[:, 0] / pts_C[:, 2] + CX
            v = FOCAL * pts_C[:, 1] / pts_C[:, 2] + CY
            if np.any((u < 0) | (u > WIDTH - 1) | (v < 0) | (v > HEIGHT - 1)):
                continue
            row = f"{f},{t:g},{i},{pts_C[0, 0]:.9f},{pts_C[0, 1]:.9f},{pts_C[0, 2]:.9f}"
            if corners:
                row += "," + ",".join(f"{a:.4f},{b:.4f}" for a, b in zip(u, v))
            det.append(row)
    (root / "detections.csv").write_text("\n".join(det) + "\n", encoding="utf-8")
    if groundtruth:
        (root / "groundtruth.csv").write_text("\n".join(gt) + "\n", encoding="utf-8")
    return {"t": t_frames, "frame": frame_ids, "p_L": np.array(P), "R_L_B": np.array(RR), "o_la": o_la,
            "v_L": v_L, "n_detections": len(det) - 1}
