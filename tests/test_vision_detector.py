"""The fast landmark detector against the renderer's truth.

Frames come from :func:`fgloc.vision.render.render_frame` (the printed artwork through the
spec's camera model with the simulator camera's distortion, default blur, noise, brightness,
textured ground) at reduced resolution to keep the suite fast; the truth is the renderer's
exact corner pixels and the true pose, both independent of the detector.
"""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from fgloc.errors import VisionError
from fgloc.flight import Landmark, LandmarkMap
from fgloc.frames import R_L_B_from_autopilot, body_to_camera
from fgloc.sim import load_sim_config
from fgloc.sim.simulate import make_camera
from fgloc.vision.detector import Detector, DetectorConfig, board_geometry
from fgloc.vision.render import RenderConfig, camera_pose, project_points, render_frame, scale_camera, sheet_in_view
from fgloc.vision.thesis_detector import detect_thesis

SCALE = 0.4          # 1037 x 778 frames: squares of 20-70 px at 1-3.5 m


@pytest.fixture(scope="module")
def camera():
    return scale_camera(make_camera(load_sim_config().camera), SCALE)


def all_ids_map(ids=range(16)):
    return LandmarkMap(0.07, (4, 5), 4, tuple(Landmark(int(i), np.array([float(i), 0.0, 0.0])) for i in ids))


def sheets_under(camera, R_L_B, p_L, ids, rng, spread=0.42):
    """Sheets of the given ids at random non-overlapping places/yaws under the camera."""
    alt = p_L[2]
    c = p_L + R_L_B @ camera.R_body_camera @ np.array([0.0, 0.0, alt])
    c[2] = 0.0
    placed = []
    for _ in range(400):
        if len(placed) == len(ids):
            break
        pos = c + np.r_[rng.uniform(-spread, spread, 2) * alt * np.array([1.0, 0.75]), 0.0]
        if all(np.linalg.norm(pos - q.position) > 0.62 for q in placed):
            placed.append(Landmark(int(ids[len(placed)]), pos, float(rng.uniform(-np.pi, np.pi))))
    return LandmarkMap(0.07, (4, 5), 4, tuple(placed))


def random_frames(camera, n, seed, config=None):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        alt = rng.uniform(1.0, 3.5)
        R_L_B = R_L_B_from_autopilot(*rng.uniform(-np.radians(15), np.radians(15), 2), rng.uniform(-np.pi, np.pi), 0.0)
        p_L = np.array([0.0, 0.0, alt])
        layout = sheets_under(camera, R_L_B, p_L, rng.choice(16, int(rng.integers(3, 7)), replace=False), rng)
        image, truth = render_frame(camera, layout, R_L_B, p_L, config or RenderConfig(), rng)
        in_view = {lm.id for lm in layout.landmarks if sheet_in_view(camera, layout, lm.id, R_L_B, p_L)}
        out.append((image, layout, truth, in_view, R_L_B, p_L))
    return out


def match(boards, truth, tol=3.0):
    """{true id: detection} for detections whose corner 0 is within tol px of a true board's."""
    out = {}
    for b in boards:
        for lid, c in truth.items():
            if np.linalg.norm(c[0] - b.corners_px[0]) < tol:
                out[lid] = b
    return out


@pytest.fixture(scope="module")
def frames(camera):
    return random_frames(camera, 10, seed=3)


def test_recall_ids_and_corner_accuracy_on_rendered_frames(camera, frames):
    det = Detector(camera, all_ids_map())
    n_view = n_found = n_det = 0
    errs = []
    ids_seen = set()
    for image, _layout, truth, in_view, _R, _p in frames:
        res = det.detect(image)
        m = match(res.boards, truth)
        n_det += len(res.boards)
        assert len(m) == len(res.boards), "every detection is a real board"
        for lid, b in m.items():
            assert b.landmark_id == lid, "id read from the circles"
            errs.append(np.sqrt(np.mean(np.sum((b.corners_px - truth[lid]) ** 2, axis=1))))
            ids_seen.add(lid)
        n_view += len(in_view)
        n_found += len(in_view & set(m))
    assert n_view >= 20
    assert n_found / n_view >= 0.99
    rms = float(np.sqrt(np.mean(np.square(errs))))
    assert rms <= 0.15, rms
    assert len(ids_seen) >= 12


def test_every_id_decodes_and_any_in_plane_rotation_orders_corner0(camera):
    """All 16 ids at 8 yaws each (45 deg apart) straight below: corner 0 and the whole
    order match the truth, so the ID-row side was found for every rotation."""
    det = Detector(camera, all_ids_map())
    R_L_B = R_L_B_from_autopilot(0.0, 0.0, 0.0, 0.0)
    p_L = np.array([0.0, 0.0, 1.6])
    rng = np.random.default_rng(5)
    for k, yaw in enumerate(np.arange(8) * np.pi / 4 + 0.1):
        ids = [(2 * k + j) % 16 for j in range(2)]
        layout = LandmarkMap(0.07, (4, 5), 4, (Landmark(ids[0], np.array([-0.35, -0.1, 0.0]), float(yaw)),
                                               Landmark(ids[1], np.array([0.25, 0.1, 0.0]), float(-yaw))))
        image, truth = render_frame(camera, layout, R_L_B, p_L, RenderConfig(), rng)
        got = {b.landmark_id: b for b in det.detect(image).boards}
        assert set(got) == set(ids), (yaw, sorted(got))
        for lid in ids:
            assert np.abs(got[lid].corners_px - truth[lid]).max() < 0.5


def test_pnp_corner0_in_camera_matches_truth(camera, frames):
    """p_C from the detector's PnP equals corner 0 of the true pose (to about a centimetre
    at these reduced resolutions, a few mm close up)."""
    det = Detector(camera, all_ids_map())
    checked = 0
    for image, layout, truth, _in_view, R_L_B, p_L in frames[:6]:
        for lid, b in match(det.detect(image).boards, truth).items():
            corner0_L = layout.corners_L(lid)[0]
            p_B = R_L_B.T @ (corner0_L - p_L)
            p_C = body_to_camera(p_B, camera.R_body_camera, camera.t_body_camera)
            assert np.linalg.norm(b.p_C - p_C) < 0.01 * np.linalg.norm(p_C), (lid, b.p_C, p_C)
            assert b.reprojection_rms < 0.3
            checked += 1
    assert checked >= 5


def test_mirror_image_is_never_a_landmark(camera, frames):
    """A mirrored print cannot be seen by a real camera: the handedness test rejects it
    instead of reading a wrong corner order."""
    det = Detector(camera, all_ids_map())
    image = frames[0][0]
    assert len(det.detect(image).boards) >= 1
    res = det.detect(np.ascontiguousarray(image[:, ::-1]))
    assert res.boards == () and res.unknown == ()


def test_rejections_partial_small_low_contrast_and_unknown_id(camera):
    R_L_B = R_L_B_from_autopilot(0.0, 0.0, 0.0, 0.0)
    p_L = np.array([0.0, 0.0, 2.0])
    rng = np.random.default_rng(9)
    # board 3 cut by the image's left edge (image x = -X_L at this attitude), board 5 inside
    w_half = 2.0 * camera.image_size[0] / 2 / camera.K[0, 0]
    layout = LandmarkMap(0.07, (4, 5), 4, (Landmark(3, np.array([w_half - 0.05, 0.0, 0.0]), 0.0),
                                           Landmark(5, np.array([-0.2, -0.2, 0.0]), 0.3)))
    image, truth = render_frame(camera, layout, R_L_B, p_L, RenderConfig(), rng)
    res = Detector(camera, all_ids_map()).detect(image)
    assert [b.landmark_id for b in res.boards] == [5]
    assert res.rejected["partial"] == 1
    # an id not in landmarks.yaml: found, returned apart, not used
    res = Detector(camera, all_ids_map([0, 1, 2, 3])).detect(image)
    assert res.boards == () and [b.landmark_id for b in res.unknown] == [5]
    # too small: the same board with a minimum square size above its size
    res = Detector(camera, all_ids_map(), DetectorConfig(min_square_px=200.0)).detect(image)
    assert res.boards == () and res.rejected["too_small"] >= 1
    # low contrast: ink printed nearly as light as the paper (25 grey levels < 30), on a
    # light ground so that the faint board is still a candidate
    faint = replace(RenderConfig(), ink_level=185.0, paper_level=210.0, gain_range=(1.0, 1.0),
                    offset_range=(0.0, 0.0), ground_mean=200.0, ground_contrast=5.0, vignetting=0.0)
    image, _ = render_frame(camera, layout, R_L_B, p_L, faint, rng)
    res = Detector(camera, all_ids_map()).detect(image)
    assert res.boards == () and res.rejected["low_contrast"] >= 1


def test_board_cut_by_the_image_edge_is_never_misread(camera):
    """All 12 corners well inside the image, the outermost row of squares cut by the bottom
    edge: the board is read correctly or rejected as partial, never decoded from an
    off-image (NaN) square level (which once read every ID bit as 0: id 8 -> 0)."""
    det = Detector(camera, all_ids_map())
    R_L_B, p_L = np.eye(3), np.array([0.0, 0.0, 3.0])        # image v grows with X_L
    R_C_L, p_cam = camera_pose(camera, R_L_B, p_L)
    h = camera.image_size[1]
    yaw = -np.pi / 2 + 0.45                                    # own y towards the bottom edge

    def layout(x):
        return LandmarkMap(0.07, (4, 5), 4, (Landmark(8, np.array([x, -0.1, 0.0]), yaw),))

    def lowest(x):                                             # lowest inner corner's v, px
        return project_points(camera, (layout(x).corners_L(8) - p_cam) @ R_C_L.T)[:, 1].max()

    rng = np.random.default_rng(3)
    read = 0
    for target in np.arange(h - 14.5, h - 11.9, 0.25):         # 1-2 px where corners pass, squares don't
        x = 0.5 + (target - lowest(0.5)) * 0.1 / (lowest(0.6) - lowest(0.5))
        image, _truth = render_frame(camera, layout(x), R_L_B, p_L, RenderConfig(), rng)
        res = det.detect(image)
        assert [b.landmark_id for b in res.boards + res.unknown] in ([], [8]), target
        assert all(np.isfinite(b.contrast) for b in res.boards)
        read += len(res.boards)
    assert read >= 3                                           # readable while the squares are in view


def test_image_size_must_match_camera(camera, frames):
    det = Detector(camera, all_ids_map())
    with pytest.raises(VisionError, match="camera.yaml"):
        det.detect(cv2.resize(frames[0][0], (640, 480)))


def test_design_other_than_the_spec_is_refused(camera):
    with pytest.raises(VisionError, match="landmarks.yaml"):
        board_geometry(LandmarkMap(0.07, (5, 5), 4, ()))


def test_thesis_method_finds_the_same_boards(camera, frames):
    """The thesis's repeated full-frame search and the fast detector agree on one frame."""
    image, _layout, truth, in_view, _R, _p = next(f for f in frames if len(f[3]) >= 2)
    fast = {b.landmark_id: b for b in Detector(camera, all_ids_map()).detect(image).boards}
    slow = {b.landmark_id: b for b in detect_thesis(image, camera, all_ids_map()).boards}
    assert in_view <= set(fast)
    assert set(slow) <= set(fast)
    assert len(slow) >= 1
    for lid in slow:
        assert np.abs(slow[lid].corners_px - fast[lid].corners_px).max() < 0.05
