"""The equidistant (fisheye) lens through the simulator and the smoother: a flight seen
through it smooths as accurately as the same flight through the plumb_bob lens."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from fgloc.graph import SmootherConfig, smooth
from fgloc.sim import SimConfig, simulate
from fgloc.sim.sensors import points_in_camera

pytestmark = pytest.mark.slow
FISHEYE = (-0.012, 0.006, -0.002, 0.0005)


def _rmse(tr, truth):
    err = (tr.p_L - truth.p_L)[tr.landmarks_in_view > 0]
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


def test_equidistant_flight_smooths_like_plumb_bob():
    base = SimConfig().replace(detection__pixel_sigma=0.5, duration=30.0)
    fish = base.replace(camera__distortion_model="equidistant", camera__dist=FISHEYE)
    a, b = simulate(base, seed=5), simulate(fish, seed=5)
    cam = b.flight.camera
    assert cam.distortion_model == "equidistant"
    # premise: the simulated corners are cv2.fisheye's projection of the true corners
    det = b.flight.detections
    assert len(det.frame) > 50
    for k in range(0, len(det.frame), 37):
        i = int(np.searchsorted(b.truth.t, det.t[k]))
        X_C = points_in_camera(b.truth.landmarks.corners_L(int(det.landmark_id[k])), b.truth.R_L_B[i], b.truth.p_L[i], cam)
        ref, _ = cv2.fisheye.projectPoints(X_C.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, cam.dist)
        np.testing.assert_allclose(b.truth.corners_px_true[k], ref.reshape(-1, 2), atol=1e-6)
        assert np.max(np.abs(det.corners_px[k] - ref.reshape(-1, 2))) < 5 * 0.5
    cfg = SmootherConfig()
    rm_a = _rmse(smooth(a.flight, cfg, progress=False), a.truth)
    rm_b = _rmse(smooth(b.flight, cfg, progress=False), b.truth)
    assert rm_b < 0.01
    assert rm_b < 1.3 * rm_a + 1e-3


def test_sim_config_lens_is_checked():
    from fgloc.errors import ConfigError
    from fgloc.sim import sim_config_from_mapping

    cfg = sim_config_from_mapping({"camera": {"distortion_model": "equidistant", "dist": list(FISHEYE)}})
    assert cfg.camera.distortion_model == "equidistant"
    with pytest.raises(ConfigError, match=r"simulation.camera.dist: the equidistant model takes \(4,\)"):
        sim_config_from_mapping({"camera": {"distortion_model": "equidistant"}})      # the default 5 values
    with pytest.raises(ConfigError, match="simulation.camera.distortion_model"):
        sim_config_from_mapping({"camera": {"distortion_model": "omni"}})
