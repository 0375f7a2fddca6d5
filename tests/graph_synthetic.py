"""A tiny synthetic flight built by hand with numpy for the smoother's tests: exact telemetry
(constant velocity, constant attitude, so linear interpolation and slerp are exact) at its
own rate, and noise-free detections of every landmark whose corner 0 projects into the image.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fgloc.flight import Camera, Detections, Flight, FlightMeta, Frames, GroundTruth, Landmark, LandmarkMap, Telemetry
from fgloc.frames import (R_BODY_CAMERA_THESIS, R_L_B_from_autopilot, body_to_camera, l_to_ned, matrix_to_quat)


def thesis_map(n=15, placement_sigma=None) -> LandmarkMap:
    lms = tuple(Landmark(id=i, position=np.array([0.0, i / 2, 0.0]) if i % 2 == 0 else
                         np.array([1.0, (i - 1) / 2 + 0.5, 0.0])) for i in range(n))
    return LandmarkMap(square_size=0.07, squares=(4, 5), id_bits=4, landmarks=lms, placement_sigma=placement_sigma)


def camera() -> Camera:
    f = 3.6e-3 / 1.4e-6
    return Camera(image_size=(2592, 1944), K=np.array([[f, 0, 1296.0], [0, f, 972.0], [0, 0, 1]]),
                  dist=np.zeros(5), R_body_camera=R_BODY_CAMERA_THESIS, t_body_camera=np.zeros(3), pixel_sigma=0.5)


def synthetic_flight(n_frames=20, rpy=(0.02, -0.03, 1.0), o_la=0.4, v_L=(0.05, 0.3, 0.0), p0=(0.5, 1.0, 2.0),
                     frame_rate=5.0, tel_rate=10.0, hide=(), tel_span=None, drop_tel=None, lmap=None,
                     with_corners=False):
    """(Flight, truth dict).  ``hide``: frame indices whose detections are dropped;
    ``tel_span``: (t0, t1) telemetry span (default: the frames +- 0.5 s); ``drop_tel``:
    (t0, t1) telemetry rows removed (a gap); ``with_corners``: the 12 inner corners' pixels
    too (pinhole, noise-free)."""
    lmap = lmap or thesis_map()
    cam = camera()
    t = 10.0 + np.arange(n_frames) / frame_rate
    v_L = np.asarray(v_L, float)
    p = np.asarray(p0, float) + (t - t[0])[:, None] * v_L
    R = R_L_B_from_autopilot(*rpy, o_la)
    rows = []
    for k in range(n_frames):
        if k in hide:
            continue
        for lm in lmap.landmarks:
            p_C = body_to_camera(R.T @ (lm.position - p[k]), cam.R_body_camera, cam.t_body_camera)
            uv = cam.K[:2, :2] @ (p_C[:2] / p_C[2]) + cam.K[:2, 2]
            if p_C[2] > 0 and 0 < uv[0] < 2592 and 0 < uv[1] < 1944:
                X_C = body_to_camera((lmap.corners_L(lm.id) - p[k]) @ R, cam.R_body_camera, cam.t_body_camera)
                rows.append((k, t[k], lm.id, p_C, X_C[:, :2] / X_C[:, 2:] @ cam.K[:2, :2].T + cam.K[:2, 2]))
    det = Detections(frame=np.array([r[0] for r in rows], int), t=np.array([r[1] for r in rows]),
                     landmark_id=np.array([r[2] for r in rows], int),
                     p_C=np.array([r[3] for r in rows]).reshape(-1, 3),
                     corners_px=np.array([r[4] for r in rows]).reshape(-1, 12, 2) if with_corners else None)
    t0, t1 = tel_span or (t[0] - 0.5, t[-1] + 0.5)
    t_tel = np.arange(t0 - 0.037, t1 + 0.1, 1.0 / tel_rate)
    if drop_tel is not None:
        t_tel = t_tel[(t_tel < drop_tel[0]) | (t_tel > drop_tel[1])]
    tel = Telemetry(t=t_tel, v_ned=np.tile(l_to_ned(v_L, o_la), (len(t_tel), 1)),
                    rpy=np.tile(np.asarray(rpy, float), (len(t_tel), 1)), source="synthetic telemetry")
    frames = Frames(frame=np.arange(n_frames), t=t, file=tuple(f"f{k}.png" for k in range(n_frames)))
    gt = GroundTruth(t=t, p_L=p, q_L_B=np.tile(matrix_to_quat(R), (n_frames, 1)))
    flight = Flight(root=Path("synthetic"), camera=cam, landmarks=lmap, telemetry=tel, frames=frames,
                    detections=det, groundtruth=gt, meta=FlightMeta())
    return flight, {"t": t, "p_L": p, "R_L_B": R, "o_la": o_la}
