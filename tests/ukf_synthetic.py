"""A small synthetic flight built directly from a known pose history (numpy only), for the
UKF tests: independent of the project's simulator.  Landmarks of the thesis layout, a smooth
path at ~2.5 m, telemetry at its own rate (not aligned with frames), detections computed
from the true pose (optionally with Gaussian noise in RAE)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fgloc.frames import (R_BODY_CAMERA_THESIS, autopilot_from_R_L_B, body_to_camera, euler_zyx_to_matrix,
                          l_to_ned, matrix_to_quat)
from fgloc.flight import Camera, Detections, Flight, FlightMeta, Frames, GroundTruth, Landmark, LandmarkMap, Telemetry
from fgloc.models import cartesian_to_rae, rae_to_cartesian


def thesis_layout() -> LandmarkMap:
    lms = []
    for i in range(15):
        k = i // 2
        pos = (0.0, float(k), 0.0) if i % 2 == 0 else (1.0, k + 0.5, 0.0)
        lms.append(Landmark(id=i, position=np.array(pos), yaw=0.0))
    return LandmarkMap(square_size=0.07, squares=(4, 5), id_bits=4, landmarks=tuple(lms))


def pose(t, yaw0=1.2):
    """True body position in L (n, 3) and R_L_B (n, 3, 3) at times t: a slow S over the layout,
    yaw swinging +-0.3 rad about ``yaw0``."""
    t = np.asarray(t, float)
    p = np.stack([0.5 + 0.4 * np.sin(0.25 * t), 1.0 + 0.12 * t, 2.5 + 0.2 * np.sin(0.15 * t)], -1)
    yaw = yaw0 + 0.3 * np.sin(0.2 * t)
    pitch = 0.03 * np.sin(0.5 * t)
    roll = 0.04 * np.cos(0.4 * t)
    return p, euler_zyx_to_matrix(roll, pitch, yaw)


def velocity_L(t, h=1e-5):
    return (pose(np.asarray(t) + h)[0] - pose(np.asarray(t) - h)[0]) / (2 * h)   # position does not depend on yaw0


def make_flight(duration=20.0, frame_rate=5.0, tel_rate=10.0, o_la=0.3, rae_sigma=None,
                hidden=(), rng=None, extra_ids=(), time_offset=0.0, yaw0=1.2) -> tuple[Flight, dict]:
    """(flight, truth) with truth = {"t", "p_L", "R_L_B", "o_la"} at the frame times.

    ``rae_sigma``: (sigma_R_C, sigma_az, sigma_el) adds noise with sigma_R^2 = C R^4 when given.
    ``hidden``: (t0, t1) intervals with no detections.  ``extra_ids``: unknown ids also
    "detected" at every frame (to test skipping).
    """
    rng = np.random.default_rng(rng)
    lm = thesis_layout()
    t_f = np.arange(0.0, duration, 1.0 / frame_rate) + 0.05
    t_tel = np.arange(-0.33, duration + 0.5, 1.0 / tel_rate)
    # world time = telemetry clock; a frame stamped t (camera clock) is taken at t + time_offset
    p_f, R_f = pose(t_f + time_offset, yaw0)
    _, R_tel = pose(t_tel, yaw0)
    v_ned = l_to_ned(velocity_L(t_tel), o_la)
    roll, pitch, yaw = autopilot_from_R_L_B(R_tel, o_la)
    tel = Telemetry(t=t_tel, v_ned=v_ned, rpy=np.stack([roll, pitch, yaw], -1))
    cam = Camera(image_size=(2592, 1944), K=np.array([[2571.4, 0, 1296.0], [0, 2571.4, 972.0], [0, 0, 1]]),
                 dist=np.zeros(5), R_body_camera=R_BODY_CAMERA_THESIS.copy(), t_body_camera=np.zeros(3))
    rows = {"frame": [], "t": [], "id": [], "p_C": []}
    for k, (tk, pk, Rk) in enumerate(zip(t_f, p_f, R_f)):
        if any(a <= tk <= b for a, b in hidden):
            continue
        for L in lm.landmarks:
            v_B = Rk.T @ (L.position - pk)
            v_C = body_to_camera(v_B, cam.R_body_camera)
            if v_C[2] <= 0 or abs(v_C[0] / v_C[2]) > 0.45 or abs(v_C[1] / v_C[2]) > 0.33:
                continue
            if rae_sigma is not None:
                rae = cartesian_to_rae(v_B)
                c, sa, se = rae_sigma
                rae = rae + rng.normal(size=3) * np.array([np.sqrt(c) * rae[0] ** 2, sa, se])
                v_C = body_to_camera(rae_to_cartesian(rae), cam.R_body_camera)
            rows["frame"].append(k); rows["t"].append(tk); rows["id"].append(L.id); rows["p_C"].append(v_C)
        for j in extra_ids:
            rows["frame"].append(k); rows["t"].append(tk); rows["id"].append(j); rows["p_C"].append(np.array([0.1, 0.1, 2.0]))
    det = Detections(frame=np.array(rows["frame"], int), t=np.array(rows["t"]), landmark_id=np.array(rows["id"], int),
                     p_C=np.array(rows["p_C"]).reshape(-1, 3))
    frames = Frames(frame=np.arange(len(t_f)), t=t_f, file=tuple(f"{k:05d}.png" for k in range(len(t_f))))
    gt = GroundTruth(t=t_f, p_L=p_f, q_L_B=matrix_to_quat(R_f))
    flight = Flight(root=Path("synthetic"), camera=cam, landmarks=lm, telemetry=tel, frames=frames,
                    detections=det, groundtruth=gt, meta=FlightMeta(time_offset=time_offset))
    return flight, {"t": t_f, "p_L": p_f, "R_L_B": R_f, "o_la": o_la}
