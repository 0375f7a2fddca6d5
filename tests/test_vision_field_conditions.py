"""A field's bad day: the renderer's conditions do what they name, and the detector keeps
every readable sheet under them with its right id (and never reads a wrong one).

Frames from :func:`fgloc.vision.render.render_frame` at reduced resolution (the simulator's
camera at 0.4: 1037 x 778) looking straight down on two sheets; the truth is the renderer's
corners and the ids it drew, independent of the detector.  At 1.3 m the ID rings are resolved
(squares of ~55 px), at 2.4 m they are not (~30 px): both ways of finding a circle's black.
"""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from fgloc.errors import ConfigError
from fgloc.flight import Landmark, LandmarkMap
from fgloc.frames import R_L_B_from_autopilot, rot_z
from fgloc.vision import artwork
from fgloc.sim import load_sim_config
from fgloc.sim.simulate import make_camera
from fgloc.vision.detector import Detector, DetectorConfig
from fgloc.vision.render import (FIELD_CONDITIONS, FieldDay, Glare, RenderConfig, Shadow, draw_field_day,
                                 glare_radiance, jpeg_roundtrip, motion_blur_kernel, render_frame, scale_camera,
                                 shadow_factor, sheet_in_view, sheet_targets)

SCALE = 0.4
IDS = (5, 10)                      # bits 0101 and 1010: both kinds of circle at every place
R_DOWN = R_L_B_from_autopilot(0.0, 0.0, 0.0, 0.0)
QUIET = replace(RenderConfig(), noise_sigma=0.0, gain_range=(1.0, 1.0), offset_range=(0.0, 0.0), vignetting=0.0,
                blur_sigma=0.0, ground_contrast=0.0)


@pytest.fixture(scope="module")
def camera():
    return scale_camera(make_camera(load_sim_config().camera), SCALE)


def all_ids_map():
    return LandmarkMap(0.07, (4, 5), 4, tuple(Landmark(i, np.array([float(i), 0.0, 0.0])) for i in range(16)))


def scene(alt, yaws=(0.4, 2.6)):
    """Two sheets side by side (their centres 0.23 alt either side along X_L, the image's
    width) under a camera at ``alt`` looking straight down."""
    mid_own = np.r_[artwork.sheet_outline_own(0.07).mean(0), 0.0]
    sheets = []
    for lid, yaw, y in zip(IDS, yaws, (-0.23 * alt, 0.23 * alt)):
        sheets.append(Landmark(lid, np.array([y, 0.0, 0.0]) - rot_z(yaw) @ mid_own, yaw))
    return LandmarkMap(0.07, (4, 5), 4, tuple(sheets)), np.array([0.0, 0.0, alt])


def found(det, image, truth, tol=3.0):
    """{true id: detection} for every detection near a true board, and the wrong ids."""
    res = det.detect(image)
    out, wrong = {}, []
    for b in res.boards + res.unknown:
        near = [lid for lid, c in truth.items() if np.linalg.norm(c[0] - b.corners_px[0]) < tol]
        assert near, "a detection where no board is"
        if b.landmark_id == near[0]:
            out[near[0]] = b
        else:
            wrong.append((near[0], b.landmark_id))
    return out, wrong


# --------------------------------------------------------------------------- the renderer
def test_shadow_darkens_its_side_by_the_stated_factor_and_leaves_the_frame_alone(camera):
    layout, p_L = scene(1.3)
    w, h = camera.image_size
    shadow = Shadow((w / 2.0, h / 2.0), (np.cos(0.3), np.sin(0.3)), 0.45, 5.0)
    plain, _ = render_frame(camera, layout, R_DOWN, p_L, QUIET, rng=1)
    shaded, _ = render_frame(camera, layout, R_DOWN, p_L, QUIET, rng=1, field=FieldDay(shadow=shadow))
    vv, uu = np.mgrid[0:h, 0:w]
    d = (uu - w / 2.0) * np.cos(0.3) + (vv - h / 2.0) * np.sin(0.3)
    dark, lit = d > 2.5 + 1, d < -2.5 - 1
    # both rounded to 8 bits: 0.5 + 0.55 * 0.5 grey levels at most
    assert np.abs(shaded[dark].astype(float) - 0.55 * plain[dark]).max() <= 0.5 + 0.55 * 0.5 + 1e-9
    assert np.abs(shaded[lit].astype(float) - plain[lit]).max() <= 0.5
    # in the penumbra, between the two levels; half the darkening on the line
    f = shadow_factor((h, w), shadow)
    assert np.all((f >= 0.55 - 1e-6) & (f <= 1.0 + 1e-6))
    assert abs(float(shadow_factor((1, 3), Shadow((1.0, 0.0), (1.0, 0.0), 0.45, 5.0))[0, 1]) - (1 - 0.225)) < 1e-6
    # drawn from the config: the frame's brightness and noise are those without conditions
    noisy = replace(RenderConfig(), ground_contrast=0.0)
    a, _ = render_frame(camera, layout, R_DOWN, p_L, noisy, rng=4)
    b, _ = render_frame(camera, layout, R_DOWN, p_L, replace(noisy, conditions=("shadow",), aim_conditions=False),
                        rng=4)
    c, _ = render_frame(camera, layout, R_DOWN, p_L, replace(noisy, conditions=("shadow",), aim_conditions=False),
                        rng=4)
    assert np.abs(b.astype(int) - c.astype(int)).max() == 0      # seeded: the same draw again
    # the conditions come from a child of the frame's generator: drawn again from it, the
    # shadow leaves the lit side as it was (the same brightness and noise) and darkens the other
    drawn = draw_field_day(replace(noisy, conditions=("shadow",), aim_conditions=False), camera,
                           np.random.default_rng(4).spawn(1)[0]).shadow
    f = shadow_factor((h, w), drawn)
    away = np.ones((9, 9), np.uint8)                             # beyond the optical blur's reach
    lit = cv2.erode((f == 1.0).astype(np.uint8), away).astype(bool)
    shaded = cv2.erode((f == np.float32(1.0 - drawn.darkening)).astype(np.uint8), away).astype(bool)
    assert lit.any() and shaded.any()
    assert np.abs(a[lit].astype(int) - b[lit].astype(int)).max() == 0
    # darkened before the frame's offset (+-10 of ~100 grey levels) and noise: the mean, to 0.06
    assert np.mean(b[shaded]) / np.mean(a[shaded]) == pytest.approx(1.0 - drawn.darkening, abs=0.06)


def test_jpeg_condition_is_a_quality_75_roundtrip(camera):
    layout, p_L = scene(1.3)
    plain, _ = render_frame(camera, layout, R_DOWN, p_L, RenderConfig(), rng=2)
    jpg, _ = render_frame(camera, layout, R_DOWN, p_L, RenderConfig(), rng=2, field=FieldDay(jpeg_quality=75))
    ref = cv2.imdecode(cv2.imencode(".jpg", plain, [cv2.IMWRITE_JPEG_QUALITY, 75])[1], cv2.IMREAD_UNCHANGED)
    assert np.abs(jpg.astype(int) - ref.astype(int)).max() <= 1
    err75 = np.sqrt(np.mean((jpg.astype(float) - plain) ** 2))
    err95 = np.sqrt(np.mean((jpeg_roundtrip(plain, 95).astype(float) - plain) ** 2))
    assert 0.3 < err75 < 6.0 and err95 < err75                    # lossy, more so at 75 than at 95
    # drawn from the config: the quality named there
    cfg = replace(RenderConfig(), conditions=("jpeg",), field_jpeg_quality=75)
    assert draw_field_day(cfg, camera, 0).jpeg_quality == 75


def test_glare_saturates_its_core_and_falls_off_as_a_gaussian(camera):
    layout, p_L = scene(1.3)
    w, h = camera.image_size
    g = Glare((300.0, 200.0), 12.0, 500.0)
    rad = glare_radiance((h, w), g)
    assert rad[200, 300] == pytest.approx(500.0, rel=1e-5)
    assert rad[200, 312] == pytest.approx(500.0 * np.exp(-0.5), rel=1e-4)
    assert rad[200 + 24, 300] == pytest.approx(500.0 * np.exp(-2.0), rel=1e-4)
    img, _ = render_frame(camera, layout, R_DOWN, p_L, QUIET, rng=0, field=FieldDay(glare=g))
    vv, uu = np.mgrid[0:h, 0:w]
    core = np.hypot(uu - 300, vv - 200) < 12.0
    assert np.all(img[core] == 255)                               # saturated: 500 e^-1/2 + ground > 255
    far = np.hypot(uu - 300, vv - 200) > 80.0
    plain, _ = render_frame(camera, layout, R_DOWN, p_L, QUIET, rng=0)
    assert np.abs(img[far].astype(int) - plain[far].astype(int)).max() <= 1


def test_motion_blur_kernel_is_a_centred_segment_of_its_length():
    for length, ang in ((2.0, 0.0), (3.0, 0.7), (4.0, 2.2)):
        k = motion_blur_kernel(length, ang)
        c = (np.array(k.shape) - 1) / 2.0
        vv, uu = np.mgrid[0:k.shape[0], 0:k.shape[1]]
        assert k.sum() == pytest.approx(1.0, abs=1e-6)
        du, dv = uu - c[1], vv - c[0]
        assert abs(np.sum(k * du)) < 1e-5 and abs(np.sum(k * dv)) < 1e-5          # centred: truth unmoved
        along = du * np.cos(ang) + dv * np.sin(ang)
        across = -du * np.sin(ang) + dv * np.cos(ang)
        # a uniform segment of length L has variance L^2 / 12 (plus the bilinear spread, < 1/6)
        assert length ** 2 / 12 <= np.sum(k * along ** 2) <= length ** 2 / 12 + 1 / 6 + 1e-6
        assert np.sum(k * across ** 2) <= 1 / 6 + 1e-6


def test_gamma_and_vignetting_conditions(camera):
    layout, p_L = scene(1.3)
    plain, _ = render_frame(camera, layout, R_DOWN, p_L, QUIET, rng=0)
    for gamma in (0.6, 1.6):
        img, _ = render_frame(camera, layout, R_DOWN, p_L, QUIET, rng=0, field=FieldDay(gamma=gamma))
        m = (plain > 15) & (plain < 250)
        expect = 255.0 * (plain[m] / 255.0) ** gamma
        slope = gamma * 255.0 * (plain[m] / 255.0) ** (gamma - 1.0) / 255.0          # d out / d in
        assert np.all(np.abs(img[m] - expect) <= 0.5 + 0.5 * slope + 1e-6)
    flat = replace(QUIET, ground_mean=200.0)
    empty = LandmarkMap(0.07, (4, 5), 4, ())
    w, h = camera.image_size
    img, _ = render_frame(camera, empty, R_DOWN, p_L, flat, rng=0, field=FieldDay(vignetting=0.4))
    cx, cy = camera.K[0, 2], camera.K[1, 2]
    far = max(((0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)), key=lambda p: np.hypot(p[0] - cx, p[1] - cy))
    assert img[far[1], far[0]] == pytest.approx(0.6 * 200.0, abs=1.0)
    assert img[int(round(cy)), int(round(cx))] == pytest.approx(200.0, abs=1.0)


def test_aimed_conditions_cross_the_board_and_sit_beside_the_id_row(camera):
    layout, p_L = scene(1.3)
    targets = sheet_targets(camera, layout, R_DOWN, p_L)
    assert len(targets) == 2
    cfg = replace(RenderConfig(), conditions=FIELD_CONDITIONS)
    for seed in range(20):
        day = draw_field_day(cfg, camera, seed, targets)
        assert day.names == FIELD_CONDITIONS
        assert day == draw_field_day(cfg, camera, seed, targets)          # seeded
        lo, hi = cfg.shadow_darkening
        assert lo <= day.shadow.darkening <= hi and 2.0 <= day.motion_blur[0] <= 4.0
        # the shadow's line has one of the sheets' inner corners on either side
        sides = [np.sign((t.corners - day.shadow.point) @ day.shadow.normal) for t in targets]
        assert any(s.min() < 0 < s.max() for s in sides)
        # the glare beside one sheet's ID row: on its far side from the board, adding at most
        # glare_rim at any circle's rim
        t = min(targets, key=lambda t: np.min(np.linalg.norm(t.circles - day.glare.centre, axis=1)))
        rim = np.linalg.norm(t.circles - day.glare.centre, axis=1) - t.circle_px
        assert np.all(day.glare.peak * np.exp(-rim ** 2 / (2 * day.glare.sigma_px ** 2)) <= cfg.glare_rim * 1.001)
        out = (t.circles.mean(0) - t.corners.mean(0)) / np.linalg.norm(t.circles.mean(0) - t.corners.mean(0))
        assert (np.asarray(day.glare.centre) - t.circles.mean(0)) @ out > -0.05 * t.square_px
        # and near the row: within a few glare radii of a circle's rim
        assert np.min(rim) < 3.0 * day.glare.sigma_px + t.square_px


def test_unknown_condition_and_bad_ranges_are_config_errors():
    with pytest.raises(ConfigError, match="render.conditions"):
        RenderConfig(conditions=("fog",))
    with pytest.raises(ConfigError, match="render.shadow_darkening"):
        RenderConfig(shadow_darkening=(0.5, 1.5))
    with pytest.raises(ConfigError, match="render.field_jpeg_quality"):
        RenderConfig(field_jpeg_quality=0)


# --------------------------------------------------------------------------- the detector
@pytest.mark.parametrize("alt", [1.3, 2.4])
@pytest.mark.parametrize("condition", FIELD_CONDITIONS)
def test_each_condition_alone_keeps_both_sheets_and_their_ids(camera, condition, alt):
    layout, p_L = scene(alt)
    det = Detector(camera, all_ids_map())
    cfg = replace(RenderConfig(), conditions=(condition,))
    targets = sheet_targets(camera, layout, R_DOWN, p_L)
    assert len(targets) == 2
    for seed in range(2):
        day = draw_field_day(cfg, camera, 10 * seed + 1, targets)
        image, truth = render_frame(camera, layout, R_DOWN, p_L, RenderConfig(), rng=seed, field=day)
        got, wrong = found(det, image, truth)
        assert not wrong
        assert set(got) == set(IDS), (condition, alt, seed, day)
        for lid, b in got.items():
            # a shadow edge through an inner corner pulls cornerSubPix by up to ~1 px there
            assert np.sqrt(np.mean(np.sum((b.corners_px - truth[lid]) ** 2, axis=1))) < 0.6


def _shadows_across(target, darkening=0.45):
    """Shadow edges through the board's middle and through its bottom row next to the ID row,
    at four directions each."""
    g = target.corners.reshape(4, 3, 2)
    points = (g[1:3, 1].mean(0), g[0, 1], 0.5 * (g[0, 1] + target.circles.mean(0)))
    for point in points:
        for ang in np.arange(4) * np.pi / 4 + 0.2:
            yield Shadow((float(point[0]), float(point[1])), (float(np.cos(ang)), float(np.sin(ang))), darkening, 4.0)


@pytest.mark.parametrize("alt", [1.3, 2.4])
def test_a_shadow_edge_across_the_board_keeps_the_sheet(camera, alt):
    """45 % darker beyond a 4 px penumbra through the board or past its ID row, at four
    directions: found with its id, where the board-wide black/white rule loses sheets."""
    layout, p_L = scene(alt)
    det = Detector(camera, all_ids_map())
    board_wide = Detector(camera, all_ids_map(), DetectorConfig(local_contrast=False))
    lost_board_wide = 0
    for k, target in enumerate(sheet_targets(camera, layout, R_DOWN, p_L)):
        for j, shadow in enumerate(_shadows_across(target)):
            image, truth = render_frame(camera, layout, R_DOWN, p_L, RenderConfig(), rng=j, field=FieldDay(shadow=shadow))
            lid = min(truth, key=lambda i: np.linalg.norm(truth[i] - target.corners))
            got, wrong = found(det, image, truth)
            assert not wrong
            assert lid in got, (alt, k, j, shadow)
            got_bw, wrong_bw = found(board_wide, image, truth)
            assert not wrong_bw
            lost_board_wide += lid not in got_bw
    assert lost_board_wide >= 3


def test_glare_beside_the_id_row_keeps_the_sheet(camera):
    layout, p_L = scene(1.3)
    det = Detector(camera, all_ids_map())
    cfg = replace(RenderConfig(), conditions=("glare",), glare_peak=(600.0, 600.0), glare_sigma=(0.6, 0.6))
    targets = sheet_targets(camera, layout, R_DOWN, p_L)
    for seed in range(8):
        day = draw_field_day(cfg, camera, seed, targets)
        image, truth = render_frame(camera, layout, R_DOWN, p_L, RenderConfig(), rng=seed, field=day)
        got, wrong = found(det, image, truth)
        assert not wrong
        assert set(got) == set(IDS), (seed, day)


@pytest.mark.parametrize("alt", [1.3, 2.4])
def test_never_a_wrong_id_when_the_id_row_is_not_readable(camera, alt):
    """Glare over each ID circle (a saturated spot on it, or a glint inside it the size of a
    white circle's interior), shadow edges through each circle's centre: the sheet may be
    refused, its id is never misread; the rest of the frame is unaffected."""
    layout, p_L = scene(alt)
    det = Detector(camera, all_ids_map())
    targets = sheet_targets(camera, layout, R_DOWN, p_L)
    refused = kept = 0
    days = []
    for t in targets:
        for c in t.circles:
            for sigma, peak in ((0.3, 600.0), (0.07, 400.0)):
                days.append(FieldDay(glare=Glare((float(c[0]), float(c[1])), sigma * t.square_px, peak)))
            for ang in (0.3, 1.9):
                days.append(FieldDay(shadow=Shadow((float(c[0]), float(c[1])), (float(np.cos(ang)), float(np.sin(ang))),
                                                   0.5, 3.0)))
    for j, day in enumerate(days):
        image, truth = render_frame(camera, layout, R_DOWN, p_L, RenderConfig(), rng=j, field=day)
        got, wrong = found(det, image, truth)
        assert not wrong, (alt, j, day)
        kept += len(got)
        refused += 2 - len(got)
    assert refused >= len(days) // 6                                # the saturated circles are refused
    assert kept >= len(days)                                         # and the other sheet kept
