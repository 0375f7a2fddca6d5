"""The equidistant (fisheye) lens through the renderer and the detector: frames rendered
through cv2.fisheye's model, landmarks found at the true corners and posed by PnP."""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from fgloc.flight import Landmark, LandmarkMap
from fgloc.frames import R_L_B_from_autopilot
from fgloc.sim import load_sim_config
from fgloc.sim.simulate import make_camera
from fgloc.vision.detector import Detector
from fgloc.vision.render import RenderConfig, camera_pose, render_frame, scale_camera, true_corners_px

FISHEYE = np.array([-0.03, 0.01, -0.004, 0.001])


def _fisheye_camera():
    cam = scale_camera(make_camera(load_sim_config().camera), 0.4)
    K = cam.K.copy()
    K[0, 0] = K[1, 1] = 0.6 * K[0, 0]                # a wider lens than the Raspicam
    return replace(cam, K=K, dist=FISHEYE, distortion_model="equidistant")


def test_fisheye_frame_rendered_detected_and_posed():
    cam = _fisheye_camera()
    rng = np.random.default_rng(1)
    R_L_B = R_L_B_from_autopilot(0.05, -0.08, 0.3, 0.0)
    p_L = np.array([0.2, 0.1, 1.5])
    layout = LandmarkMap(0.07, (4, 5), 4, (Landmark(3, np.array([-0.2, -0.3, 0.0]), 0.2),
                                           Landmark(6, np.array([0.9, 0.3, 0.0]), -0.5),
                                           Landmark(9, np.array([-1.1, 0.6, 0.0]), 1.0)))
    image, truth = render_frame(cam, layout, R_L_B, p_L, RenderConfig(), rng)
    # the truth corners are cv2.fisheye's projection (an independent implementation)
    R_C_L, p_cam = camera_pose(cam, R_L_B, p_L)
    for lid, uv in true_corners_px(cam, layout, R_L_B, p_L).items():
        X_C = (layout.corners_L(lid) - p_cam) @ R_C_L.T
        ref, _ = cv2.fisheye.projectPoints(X_C.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, cam.dist)
        np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-8)
    assert set(truth) == {3, 6, 9}, "premise: all three sheets are in view, one far off axis"
    det = Detector(cam, layout).detect(image)
    found = {b.landmark_id: b for b in det.boards}
    assert set(found) == {3, 6, 9}
    for lid, b in found.items():
        assert np.sqrt(np.mean(np.sum((b.corners_px - truth[lid]) ** 2, axis=1))) < 0.3
        p_C_true = (layout.corners_L(lid)[0] - p_cam) @ R_C_L.T
        assert np.linalg.norm(b.p_C - p_C_true) < 0.005     # metres, 1.5 m up
    # read as a plumb_bob lens, the far board's pose is off: the model is used
    plumb = replace(cam, dist=np.r_[FISHEYE, 0.0], distortion_model="plumb_bob")
    wrong = {b.landmark_id: b for b in Detector(plumb, layout).detect(image).boards}
    far = 9                                          # 40 degrees off axis
    p_C_true = (layout.corners_L(far)[0] - p_cam) @ R_C_L.T
    assert np.linalg.norm(wrong[far].p_C - p_C_true) > 0.05
