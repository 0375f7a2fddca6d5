"""The image renderer: geometry against cv2.projectPoints and hand-derived pinhole values,
sub-pixel placement measured on the pixels, OpenCV's own chessboard finder on rendered
frames, the ID circles, brightness and the flight writer."""
from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from fgloc.errors import ConfigError, FglocError, VisionError
from fgloc.flight import Camera, Frames, Landmark, LandmarkMap, read_camera, read_frames
from fgloc.frames import R_BODY_CAMERA_THESIS, rot_x, rot_y, rot_z
from fgloc.vision import artwork
from fgloc.vision.render import (RenderConfig, distort_normalised, exposure_offsets, load_render_config, ray_map,
                                 read_truth_corners, render_flight, render_frame, render_frame_moving, scale_camera,
                                 texture_level, true_corners_px, undistort_normalised)

DIST = np.array([-0.03, 0.02, 0.0008, -0.0005, 0.0])


def make_camera(scale: float, dist=DIST) -> Camera:
    w, h = int(2592 * scale), int(1944 * scale)
    f = 2571.4 * scale
    return Camera((w, h), np.array([[f, 0, w / 2 - 0.3], [0, f, h / 2 + 0.2], [0, 0, 1.0]]), np.asarray(dist, float),
                  R_BODY_CAMERA_THESIS.copy(), np.zeros(3))


def thesis_layout(n=6, yaws=None) -> LandmarkMap:
    yaws = yaws or [0.0] * n
    return LandmarkMap(0.07, (4, 5), 4, tuple(
        Landmark(i, np.array([(i % 2) * 1.0, i // 2 + 0.5 * (i % 2), 0.0]), yaws[i]) for i in range(n)))


#: a tilted, yawed pose over the layout from which two or more sheets are fully in view
R_TILT = rot_z(0.7) @ rot_y(0.12) @ rot_x(-0.09)
P_TILT = np.array([0.45, 1.05, 1.7])


def expected_corners(camera: Camera, landmarks: LandmarkMap, R_L_B, p_L) -> dict[int, np.ndarray]:
    """Independent truth: the spec's corner formula, the spec's mounting, cv2.projectPoints
    with a world pose (rvec, tvec)."""
    R_C_L = (R_L_B @ camera.R_body_camera).T
    p_cam = p_L + R_L_B @ camera.t_body_camera
    rvec, _ = cv2.Rodrigues(R_C_L)
    tvec = -R_C_L @ p_cam
    out = {}
    for lm in landmarks.landmarks:
        k = np.arange(12)
        own = np.c_[(k % 3) * landmarks.square_size, (k // 3) * landmarks.square_size, np.zeros(12)]
        X_L = own @ rot_z(lm.yaw).T + lm.position
        if np.any((X_L - p_cam) @ R_C_L.T[:, 2] <= 0):
            continue
        uv, _ = cv2.projectPoints(X_L, rvec, tvec, camera.K, camera.dist)
        out[lm.id] = uv.reshape(-1, 2)
    return out


def test_config_file_equals_dataclass_defaults(tmp_path):
    assert load_render_config() == RenderConfig()
    bad = tmp_path / "r.yaml"
    bad.write_text("render:\n  supersample: 3\n  blurr: 1.0\n")
    with pytest.raises(ConfigError, match="blurr"):
        load_render_config(bad)
    bad.write_text("render:\n  supersample: 0\n")
    with pytest.raises(ConfigError, match="supersample"):
        load_render_config(bad)


def test_distortion_model_matches_opencv_and_inverts():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.6, 0.6, (200, 2))
    uv, _ = cv2.projectPoints(np.c_[xy, np.ones(200)], np.zeros(3), np.zeros(3), np.eye(3), DIST)
    np.testing.assert_allclose(distort_normalised(xy, DIST), uv.reshape(-1, 2), atol=1e-12)
    np.testing.assert_allclose(undistort_normalised(uv.reshape(-1, 2), DIST, iterations=8), xy, atol=1e-12)


def test_ray_map_reprojects_onto_every_pixel():
    cam = make_camera(0.125)
    rays = ray_map(cam)
    h, w = rays.shape[:2]
    assert (w, h) == cam.image_size
    uv, _ = cv2.projectPoints(np.c_[rays.reshape(-1, 2), np.ones(w * h)], np.zeros(3), np.zeros(3), cam.K, cam.dist)
    U, V = np.meshgrid(np.arange(w), np.arange(h))
    np.testing.assert_allclose(uv.reshape(h, w, 2), np.stack([U, V], -1), atol=1e-7)


def test_scale_camera_keeps_pixel_centre_convention():
    full = make_camera(1.0)
    half = scale_camera(full, 0.5)
    assert half.image_size == (1296, 972)
    X = np.array([[0.3, -0.2, 2.0], [-0.5, 0.4, 3.0]])
    u_full, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), full.K, full.dist)
    u_half, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), half.K, half.dist)
    np.testing.assert_allclose(u_half.reshape(-1, 2), (u_full.reshape(-1, 2) + 0.5) * 0.5 - 0.5, atol=1e-9)


@pytest.fixture(scope="module")
def tilted_frame():
    cam = make_camera(0.5)
    lms = thesis_layout(6, yaws=[0.0, 0.3, -0.5, 0.0, 1.2, 0.0])
    image, corners = render_frame(cam, lms, R_TILT, P_TILT, RenderConfig(), rng=11)
    return cam, lms, image, corners


def test_truth_corners_equal_projectpoints(tilted_frame):
    cam, lms, image, corners = tilted_frame
    assert image.shape == (972, 1296) and image.dtype == np.uint8
    expected = expected_corners(cam, lms, R_TILT, P_TILT)
    w, h = cam.image_size
    inside = {i for i, uv in expected.items()
              if np.all((uv >= 0) & (uv <= [w - 1, h - 1]))}
    assert set(corners) == inside and len(inside) >= 2
    for i in inside:
        np.testing.assert_allclose(corners[i], expected[i], atol=1e-9)


def _find_board(image, uv_truth):
    """cv2.findChessboardCorners + cornerSubPix on a crop around one sheet (the thesis's
    detector), matched to the truth by nearest neighbour."""
    sq = np.linalg.norm(uv_truth[1] - uv_truth[0])
    x0, y0 = np.maximum(np.floor(uv_truth.min(0) - 1.7 * sq), 0).astype(int)
    x1, y1 = np.ceil(uv_truth.max(0) + 1.7 * sq).astype(int)
    crop = image[y0:y1, x0:x1]
    ok, found = cv2.findChessboardCorners(crop, (3, 4))
    assert ok, "OpenCV does not find the rendered board"
    found = cv2.cornerSubPix(crop, found, (5, 5), (-1, -1),
                             (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)).reshape(-1, 2) + [x0, y0]
    d = np.linalg.norm(found[:, None] - uv_truth[None], axis=2)
    assert len(set(d.argmin(axis=1))) == 12
    return d.min(axis=1)


def test_opencv_finds_rendered_corners_at_the_truth(tilted_frame):
    cam, lms, image, corners = tilted_frame
    errors = np.concatenate([_find_board(image, uv) for uv in corners.values()])
    assert errors.max() < 0.2
    assert np.sqrt(np.mean(errors ** 2)) < 0.1


def test_id_circles_and_handedness_in_the_image(tilted_frame):
    """The circle under column b is dark iff bit b of the id: the sheet is neither mirrored
    nor rotated (a mirrored sheet would put bit 3 where bit 0 is)."""
    cam, lms, image, corners = tilted_frame
    R_C_L = (R_TILT @ cam.R_body_camera).T
    smooth = cv2.blur(image, (3, 3)).astype(float)
    darkest = cv2.erode(image, np.ones((3, 3), np.uint8)).astype(float)
    by_id = lms.by_id()

    def px(lm, sheet_mm):
        own = artwork.sheet_to_own(np.asarray(sheet_mm, float))
        X_L = np.r_[own, 0.0] @ rot_z(lm.yaw).T + lm.position
        uv, _ = cv2.projectPoints((X_L - P_TILT) @ R_C_L.T, np.zeros(3), np.zeros(3), cam.K, cam.dist)
        u, v = np.round(uv.ravel()).astype(int)
        return (v, u) if (0 <= u < image.shape[1] and 0 <= v < image.shape[0]) else None

    checked = 0
    for i in corners:
        lm = by_id[i]
        paper = smooth[px(lm, (78.5, 390.0))]          # paper between circles 0 and 1
        ink = smooth[px(lm, (43.5, 45.0))]             # the top-left (black) square
        mid = 0.5 * (paper + ink)
        assert paper - ink > 80
        for b, (cx, cy) in enumerate(artwork.circle_centres_mm()):
            centre, rim = px(lm, (cx, cy)), px(lm, (cx + 18.0, cy))
            if centre is None or rim is None:
                continue
            assert (smooth[centre] < mid) == bool((i >> b) & 1), (i, b)
            assert darkest[rim] < mid, (i, b)
            checked += 1
    assert checked >= 8


@pytest.mark.parametrize("depth", [0.25, 1.0, 2.9])   # magnified texture .. coarse mip level
def test_subpixel_edges_on_a_fronto_parallel_view(depth):
    """Looking straight down without distortion, blur, noise or vignetting, each square edge
    of the sheet lands where the pinhole model puts it: measured as the area under the
    pixel profile (exact for any symmetric anti-aliasing), to a few hundredths of a pixel."""
    cam = make_camera(0.25, dist=np.zeros(5))
    lms = LandmarkMap(0.07, (4, 5), 4, (Landmark(9, np.zeros(3), 0.0),))
    cfg = replace(RenderConfig(), blur_sigma=0.0, noise_sigma=0.0, vignetting=0.0, gain_range=(1.0, 1.0),
                  offset_range=(0.0, 0.0))
    p = np.array([0.07, 0.08, depth])
    image, _ = render_frame(cam, lms, np.eye(3), p, cfg, rng=0)
    f, cx, cy = cam.K[0, 0] / depth, cam.K[0, 2], cam.K[1, 2]       # pixels per metre on the sheet
    # R_L_B = I with the thesis mounting: u grows with Y_L, v with X_L
    u = int(round(f * (0.105 - p[1]) + cx))                    # own y = 0.105 m: middle of a square row
    ink = (cfg.paper_level - image[:, u].astype(float)) / (cfg.paper_level - cfg.ink_level)
    v_lo, v_hi = int(f * (-0.07 - p[0]) + cy) + 3, int(f * (0.21 - p[0]) + cy) - 3
    inner_edges = [f * (a - p[0]) + cy for a in (0.0, 0.07, 0.14)]
    measured = []
    for e in inner_edges:
        half = int(min(6, 0.4 * f * 0.07))
        lo, hi = int(e) - half, int(e) + half + 1
        seg = np.clip(ink[lo:hi], 0, 1)
        dark_first = seg[0] > 0.5
        measured.append(lo - 0.5 + seg.sum() if dark_first else hi - 0.5 - seg.sum())
    assert v_lo < min(inner_edges) and max(inner_edges) < v_hi or depth < 0.5
    np.testing.assert_allclose(measured, inner_edges, atol=0.03)


def test_texture_level_matches_the_sample_spacing():
    assert texture_level(0.3, 254.0) == 254.0                  # magnification: the finest raster
    assert texture_level(1.0, 254.0) == 254.0
    assert texture_level(2.0, 254.0) == pytest.approx(127.0)
    assert texture_level(2.9, 254.0) == pytest.approx(254.0 / 2 ** 1.5)


def test_brightness_changes_between_frames_over_a_fixed_ground():
    cam = make_camera(0.125)
    lms = thesis_layout(2)
    a, _ = render_frame(cam, lms, R_TILT, P_TILT, RenderConfig(), rng=1)
    b, _ = render_frame(cam, lms, R_TILT, P_TILT, RenderConfig(), rng=2)
    a2, _ = render_frame(cam, lms, R_TILT, P_TILT, RenderConfig(), rng=1)
    np.testing.assert_array_equal(a, a2)                       # deterministic given rng
    assert abs(a.mean() - b.mean()) > 1.0                        # gain/offset differ
    fa, fb = a.astype(float).ravel(), b.astype(float).ravel()
    assert np.corrcoef(fa, fb)[0, 1] > 0.98                      # the same scene
    assert a.std() > 10                                          # a textured ground, not a flat one
    colour, _ = render_frame(cam, lms, R_TILT, P_TILT, replace(RenderConfig(), color=True), rng=1)
    assert colour.shape == a.shape + (3,)


def test_bad_inputs_raise_vision_errors():
    cam = make_camera(0.125)
    odd = LandmarkMap(0.07, (5, 6), 4, (Landmark(0, np.zeros(3), 0.0),))
    with pytest.raises(VisionError, match="squares"):
        render_frame(cam, odd, np.eye(3), np.array([0, 0, 1.0]))
    with pytest.raises(VisionError):
        render_frame(cam, thesis_layout(1), np.eye(3), np.array([0, np.nan, 1.0]))
    assert issubclass(VisionError, FglocError)
    folding = replace(cam, dist=np.array([-1.5, 0.0, 0.0, 0.0, 0.0]))    # r_d(r) turns back inside the image
    with pytest.raises(VisionError, match="cannot be inverted"):
        render_frame(folding, thesis_layout(1), np.eye(3), np.array([0, 0, 1.0]))
    rational = replace(cam, dist=np.array([-0.03, 0.02, 0, 0, 0, 0.1, 0, 0]))
    with pytest.raises(VisionError, match="5-coefficient"):
        render_frame(rational, thesis_layout(1), np.eye(3), np.array([0, 0, 1.0]))


def _fake_result(camera, landmarks, R, p, t):
    n = len(t)
    frames = Frames(frame=np.arange(n), t=np.asarray(t, float), file=tuple(f"img_{k:03d}.png" for k in range(n)))
    return SimpleNamespace(flight=SimpleNamespace(camera=camera, frames=frames, landmarks=landmarks),
                           truth=SimpleNamespace(landmarks=landmarks, R_L_B=np.asarray(R), p_L=np.asarray(p), t=t))


def test_render_flight_writes_images_frames_and_truth(tmp_path):
    full = make_camera(1.0)
    lms = thesis_layout(4)
    R = np.stack([R_TILT, rot_z(0.2) @ R_TILT])
    p = np.stack([P_TILT, P_TILT + [0.05, 0.1, 0.0]])
    cfg = replace(RenderConfig(), resolution_scale=0.25)
    report = render_flight(_fake_result(full, lms, R, p, [0.0, 0.2]), tmp_path, cfg, rng=5, progress=False)
    assert report.n_frames == 2
    cam = read_camera(tmp_path / "camera.yaml")               # the scaled camera the images have
    assert cam.image_size == (648, 486)
    frames = read_frames(tmp_path / "frames.csv")
    assert frames.file == ("img_000.png", "img_001.png")
    for name in frames.file:
        img = cv2.imread(str(tmp_path / "images" / name), cv2.IMREAD_UNCHANGED)
        assert img.shape == (486, 648)
    truth = read_truth_corners(tmp_path / "truth_corners.csv")
    assert len(truth) == report.corners_rendered > 0
    for (frame, lid), uv in truth.items():
        exp = expected_corners(cam, lms, R[frame], p[frame])[lid]
        np.testing.assert_allclose(uv, exp, atol=1e-5)          # 6 decimals in the file


def test_render_flight_agrees_with_the_simulator(tmp_path):
    """Two implementations of the same projection: the simulator's noise-free corners of
    every detection row equal the renderer's truth corners."""
    from fgloc import sim
    cfg = sim.load_sim_config()
    cfg = replace(cfg, camera=replace(cfg.camera, resolution_scale=0.2),
                  trajectory=replace(cfg.trajectory, kind="hover", hover_time=1.0, climb_time=1.0, altitude=1.5))
    result = sim.simulate(cfg, seed=2)
    n = len(result.truth.t)
    keep = list(range(max(0, n - 3), n))                        # the last frames: hovering over sheets
    flight = replace(result.flight, frames=Frames(frame=result.flight.frames.frame[keep],
                                                  t=result.flight.frames.t[keep],
                                                  file=tuple(result.flight.frames.file[k] for k in keep)))
    truth = SimpleNamespace(landmarks=result.truth.landmarks, R_L_B=result.truth.R_L_B[keep],
                            p_L=result.truth.p_L[keep], t=result.truth.t[keep])
    report = render_flight(SimpleNamespace(flight=flight, truth=truth), tmp_path, RenderConfig(), rng=0, progress=False)
    rendered = read_truth_corners(report.truth_corners_csv)
    det = result.flight.detections
    checked = 0
    for row in range(len(det.frame)):
        key = (int(det.frame[row]), int(det.landmark_id[row]))
        if key[0] in flight.frames.frame:
            assert key in rendered
            np.testing.assert_allclose(rendered[key], result.truth.corners_px_true[row], atol=1e-5)
            checked += 1
    assert checked > 0


# --------------------------------------------------------------------------- a moving camera
def _moving(speed=(3.0, 0.0, 0.0), yaw_rate=1.0):
    """pose_at of a camera flying at ``speed`` m/s (L) while yawing at ``yaw_rate`` rad/s,
    at the tilted pose R_TILT, P_TILT at t = 0."""
    v = np.asarray(speed, float)

    def pose_at(t):
        t = np.atleast_1d(np.asarray(t, float))
        return rot_z(yaw_rate * t) @ R_TILT, P_TILT + t[:, None] * v
    return pose_at


def test_moving_render_without_readout_or_exposure_is_the_still_render():
    cam = make_camera(0.25)
    lms = thesis_layout(6)
    pose_at = _moving()
    a, ca = render_frame(cam, lms, R_TILT, P_TILT, RenderConfig(), rng=3)
    b, cb = render_frame_moving(cam, lms, pose_at, 0.0, RenderConfig(), rng=3)
    np.testing.assert_array_equal(a, b)
    assert sorted(ca) == sorted(cb) and all(np.allclose(ca[i], cb[i], atol=1e-9) for i in ca)
    # a still camera with an exposure time: nothing moves, nothing blurs
    still = lambda t: (np.repeat(R_TILT[None], len(np.atleast_1d(t)), 0), np.repeat(P_TILT[None], len(np.atleast_1d(t)), 0))
    c, _ = render_frame_moving(replace(cam, exposure_time=0.01), lms, still, 0.0, RenderConfig(), rng=3)
    np.testing.assert_array_equal(a, c)


def test_rolling_shutter_render_puts_corners_at_their_row_time():
    """A 50 ms readout of a camera moving 3 m/s and yawing 1 rad/s: the detector finds each
    corner where the projection at that corner's own row time puts it, pixels away from
    the frame-time (global shutter) projection."""
    from fgloc.vision.detector import Detector

    cam = replace(make_camera(0.25), readout_time=0.05)
    lms = thesis_layout(6)
    pose_at = _moving()
    image, truth = render_frame_moving(cam, lms, pose_at, 0.0, replace(RenderConfig(), rs_block_rows=1), rng=4)
    # the truth is the row-time projection, checked here against an independent projection
    H = cam.image_size[1]
    for lid, uv in truth.items():
        for c in range(12):
            R, p = pose_at(0.05 * uv[c, 1] / H)
            np.testing.assert_allclose(expected_corners(cam, lms, R[0], p[0])[lid][c], uv[c], atol=1e-6)
    glob = true_corners_px(cam, lms, R_TILT, P_TILT)
    assert max(np.abs(glob[i] - truth[i]).max() for i in truth if i in glob) > 5.0   # premise
    boards = {b.landmark_id: b.corners_px for b in Detector(cam, lms).detect(image).boards}
    common = sorted(set(boards) & set(truth))
    assert len(common) >= 2
    err = np.concatenate([boards[i] - truth[i] for i in common])
    assert np.sqrt(np.mean(err**2)) < 0.1 and np.abs(err).max() < 0.35


def test_exposure_blur_lowers_the_gradient_energy():
    cam = make_camera(0.25)
    lms = thesis_layout(6)
    cfg = replace(RenderConfig(), noise_sigma=0.0, blur_sigma=0.0, gain_range=(1.0, 1.0), offset_range=(0.0, 0.0))
    pose_at = _moving(speed=(2.0, 0.0, 0.0), yaw_rate=0.0)

    def energy(img):
        g = img.astype(np.float64)
        return float(np.sum(cv2.Sobel(g, cv2.CV_64F, 1, 0) ** 2 + cv2.Sobel(g, cv2.CV_64F, 0, 1) ** 2))

    sharp, _ = render_frame_moving(cam, lms, pose_at, 0.0, cfg, rng=0)
    blurred, _ = render_frame_moving(replace(cam, exposure_time=0.01), lms, pose_at, 0.0, cfg, rng=0)
    assert len(exposure_offsets(replace(cam, exposure_time=0.01), lms, pose_at, 0.0, cfg)) > 4
    assert energy(blurred) < 0.8 * energy(sharp)
    # the blur is along the motion (image x of a camera flying along L x, yawed by R_TILT):
    # the image stays where it was on average
    assert abs(float(blurred.mean()) - float(sharp.mean())) < 1.0


def test_render_flight_of_a_real_world_agrees_with_the_simulator(tmp_path):
    """The simulator's rolling-shutter corners through the true lens and mounting equal the
    renderer's truth corners; camera.yaml keeps the nominal camera; the detector finds the
    corners in the rendered (rolling shutter, blurred) images where the truth says."""
    import fgloc.sim as sim
    from fgloc.vision.detector import Detector

    cfg = sim.load_sim_config()
    cfg = replace(cfg, camera=replace(cfg.camera, resolution_scale=0.25),
                  trajectory=replace(cfg.trajectory, kind="hover", hover_time=4.0, climb_time=1.0, altitude=1.5,
                                     hover_radius=0.5, speed=1.0))
    world = sim.load_world("real").only("readout_time", "exposure_time", "lens", "mount_error")
    result = sim.simulate(cfg, seed=2, world=world)
    det = result.flight.detections
    keep = sorted(set(int(k) for k in det.frame))[-3:]
    fr, tr = result.flight.frames, result.truth
    flight = replace(result.flight, frames=Frames(frame=fr.frame[keep], t=fr.t[keep],
                                                  file=tuple(fr.file[k] for k in keep)))
    truth = replace(tr, t=tr.t[keep], t_capture=tr.t_capture[keep], R_L_B=tr.R_L_B[keep], p_L=tr.p_L[keep],
                    v_L=tr.v_L[keep])
    report = render_flight(replace(result, flight=flight, truth=truth), tmp_path, RenderConfig(), rng=0,
                           progress=False)
    rendered = read_truth_corners(report.truth_corners_csv)
    detector = Detector(result.flight.camera, result.flight.landmarks)
    checked, errors = 0, []
    for i, k in enumerate(keep):
        boards = {b.landmark_id: b.corners_px for b in detector.detect(
            cv2.imread(str(report.images[i]), cv2.IMREAD_GRAYSCALE)).boards}
        for row in np.flatnonzero(det.frame == k):
            key = (k, int(det.landmark_id[row]))
            np.testing.assert_allclose(rendered[key], tr.corners_px_true[row], atol=1e-5)
            checked += 1
            if key[1] in boards:
                errors.append(boards[key[1]] - tr.corners_px_true[row])
    assert checked > 0 and len(errors) > 0
    assert np.sqrt(np.mean(np.concatenate(errors) ** 2)) < 0.1
    assert not np.allclose(result.flight.camera.K, tr.camera.K)      # premise: the lens differs
