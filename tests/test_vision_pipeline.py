"""images/ -> detections.csv: pool, cache, bad input, CLI, wiring."""
from __future__ import annotations

import json
import logging
import os
import shutil
from dataclasses import replace

import cv2
import numpy as np
import pytest

from fgloc.cli import main as cli_main
from fgloc.errors import VisionError
from fgloc.flight import (Frames, Telemetry, read_detections, read_flight, write_camera, write_frames,
                          write_landmarks, write_telemetry)
from fgloc.frames import R_L_B_from_autopilot
from fgloc.sim import load_sim_config
from fgloc.sim.layouts import make_layout
from fgloc.sim.simulate import make_camera
from fgloc.vision.detector import DetectorConfig
from fgloc.vision import pipeline
from fgloc.vision.pipeline import (CACHE_NAME, detect_flight, detections_are_current, ensure_detections,
                                   flight_with_detections, read_image)
from fgloc.vision.render import RenderConfig, render_frame, scale_camera

SCALE = 0.35


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A 6-frame flight folder over the thesis layout, rendered once per module."""
    root = tmp_path_factory.mktemp("flight")
    sim = load_sim_config()
    camera = scale_camera(make_camera(sim.camera), SCALE)
    layout = make_layout(sim.layout)
    rng = np.random.default_rng(11)
    (root / "images").mkdir()
    names, truth = [], {}
    for k in range(6):
        R_L_B = R_L_B_from_autopilot(0.05 * np.sin(k), -0.04, 0.3 + 0.2 * k, 0.0)
        p_L = np.array([0.5 + 0.05 * k, 1.2 + 0.35 * k, 2.4])
        image, corners = render_frame(camera, layout, R_L_B, p_L, RenderConfig(), rng)
        names.append(f"frame_{k:06d}.png")
        cv2.imwrite(str(root / "images" / names[-1]), image)
        truth[k] = corners
    write_camera(camera, root / "camera.yaml")
    write_landmarks(layout, root / "landmarks.yaml")
    write_frames(Frames(np.arange(6), 10.0 + 0.2 * np.arange(6), tuple(names)), root / "frames.csv")
    return root, truth


@pytest.fixture
def flight(rendered, tmp_path):
    root, truth = rendered
    dst = tmp_path / "flight"
    shutil.copytree(root, dst)
    return dst, truth


def check_against_truth(det, truth):
    assert len(det.frame) >= 6
    for f, lid, corners in zip(det.frame, det.landmark_id, det.corners_px):
        assert int(lid) in truth[int(f)], "a detected id the frame really shows"
        assert np.abs(corners - truth[int(f)][int(lid)]).max() < 0.5


def test_detect_flight_writes_detections_matching_truth(flight):
    root, truth = flight
    report = detect_flight(root, workers=1, progress=False)
    det = read_detections(root / "detections.csv")
    assert det.corners_px is not None and det.corners_px.shape[1:] == (12, 2)
    check_against_truth(det, truth)
    assert report.detections == len(det.frame) and report.used == 6 and report.reused == 0
    np.testing.assert_allclose(det.t, 10.0 + 0.2 * det.frame)     # times from frames.csv
    # a pool of 2 workers gives the same rows
    detect_flight(root, workers=2, progress=False, force=True)
    det2 = read_detections(root / "detections.csv")
    np.testing.assert_array_equal(det2.landmark_id, det.landmark_id)
    np.testing.assert_allclose(det2.corners_px, det.corners_px)


def test_cache_reuses_unchanged_images_and_redoes_changed_ones(flight):
    root, _ = flight
    first = detect_flight(root, workers=1, progress=False)
    assert detections_are_current(root) is True
    again = detect_flight(root, workers=1, progress=False)
    assert again.reused == 6 and again.detections == first.detections
    img = root / "images" / "frame_000002.png"
    st = img.stat()
    os.utime(img, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    assert detections_are_current(root) is False
    third = detect_flight(root, workers=1, progress=False)
    assert third.reused == 5
    # other settings: nothing reused
    fourth = detect_flight(root, config=replace(DetectorConfig(), subpix_window=0.25), workers=1, progress=False)
    assert fourth.reused == 0


def test_ensure_detections_runs_once_then_reuses(flight):
    root, truth = flight
    path = ensure_detections(root, progress=False, workers=1)
    assert path == root / "detections.csv" and (root / CACHE_NAME).is_file()
    mtime = path.stat().st_mtime_ns
    assert ensure_detections(root, progress=False, workers=1) == path
    assert path.stat().st_mtime_ns == mtime, "unchanged images: detections.csv reused as it is"
    check_against_truth(read_detections(path), truth)


def test_detections_made_with_other_settings_stay_current_and_are_redone_with_them(flight):
    root, _ = flight
    custom = replace(DetectorConfig(), subpix_window=0.25)
    detect_flight(root, config=custom, workers=1, progress=False)
    path = root / "detections.csv"
    mtime = path.stat().st_mtime_ns
    assert detections_are_current(root) is True, "judged against the settings that made them"
    assert ensure_detections(root, progress=False, workers=1) == path
    assert path.stat().st_mtime_ns == mtime
    img = root / "images" / "frame_000004.png"
    st = img.stat()
    os.utime(img, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    ensure_detections(root, progress=False, workers=1)      # stale: redone, with the same settings
    assert detections_are_current(root) is True
    cache = json.loads((root / CACHE_NAME).read_text())
    assert cache["detector_config"]["subpix_window"] == 0.25
    assert sum(1 for e in cache["images"].values() if e) == 6


def test_a_flight_read_once_gets_its_detections_from_the_detector(flight, monkeypatch):
    """The folder is read once: detection takes the flight as read (camera, landmarks, frames
    are not read again, only the images) and hands back its detections, as written."""
    root, truth = flight
    write_telemetry(Telemetry(t=np.array([9.0, 12.0]), v_ned=np.zeros((2, 3)), rpy=np.zeros((2, 3))),
                    root / "telemetry.csv")
    fl = read_flight(root, detections=False)
    assert fl.detections is None

    def read_again(*args, **kwargs):
        raise AssertionError("a flight file read again")

    for name in ("read_camera", "read_landmarks", "read_frames", "flight_meta"):
        monkeypatch.setattr(pipeline, name, read_again)
    detected = flight_with_detections(fl, progress=False, workers=1)
    check_against_truth(detected.detections, truth)
    written = read_detections(root / "detections.csv")
    reused = flight_with_detections(fl, progress=False, workers=1)          # current now: read back
    for det in (written, reused.detections):
        for name in ("frame", "t", "landmark_id", "p_C", "corners_px"):
            np.testing.assert_array_equal(getattr(det, name), getattr(detected.detections, name))


def test_ensure_detections_keeps_detections_it_did_not_write(flight, tmp_path):
    root, _ = flight
    text = "frame,t,landmark_id,x_c,y_c,z_c\n0,10.0,0,0.1,0.2,2.0\n"
    (root / "detections.csv").write_text(text)
    assert ensure_detections(root, progress=False, workers=1) == root / "detections.csv"
    assert (root / "detections.csv").read_text() == text
    bare = tmp_path / "no_images"
    bare.mkdir()
    assert ensure_detections(bare, progress=False) is None


def test_bad_images_are_skipped_counted_and_named(flight, caplog):
    root, truth = flight
    img = root / "images"
    (img / "frame_000000.png").write_bytes(b"")                                    # zero bytes
    data = (img / "frame_000001.png").read_bytes()
    (img / "frame_000001.png").write_bytes(data[: len(data) // 2])                 # truncated
    (img / "frame_000002.png").write_bytes(b"not an image at all" * 10)           # garbage
    cv2.imwrite(str(img / "frame_000003.png"), np.zeros((100, 120), np.uint8))     # wrong size
    (img / "frame_000004.png").unlink()                                            # missing
    with caplog.at_level(logging.WARNING, logger="fgloc.vision.pipeline"):
        report = detect_flight(root, workers=1, progress=False)
    assert report.used == 1
    assert {k: v for k, v in report.skipped.items() if v} == {
        "zero_bytes": 1, "truncated": 1, "unreadable": 1, "wrong_size": 1, "missing": 1}
    text = caplog.text
    for name in ("frame_000000.png", "frame_000001.png", "frame_000002.png", "frame_000003.png", "frame_000004.png"):
        assert name in text
    assert "0 bytes" in text and "truncated PNG" in text and "camera.yaml" in text
    det = read_detections(root / "detections.csv")
    assert set(det.frame.tolist()) <= {5}
    # the last good frame gone too: one clear error
    (img / "frame_000005.png").write_bytes(b"")
    with pytest.raises(VisionError, match="no usable image"):
        detect_flight(root, workers=1, progress=False)


def test_read_image_reasons(tmp_path):
    ok = tmp_path / "a.jpg"
    cv2.imwrite(str(ok), np.full((40, 50), 128, np.uint8))
    assert read_image(ok).shape == (40, 50)
    bad = tmp_path / "b.jpg"
    bad.write_bytes(ok.read_bytes()[:-40])
    with pytest.raises(VisionError, match="truncated JPEG") as e:
        read_image(bad)
    assert e.value.reason == "truncated"
    with pytest.raises(VisionError, match="not found"):
        read_image(tmp_path / "nope.png")


def test_jpeg_with_data_after_its_end_reads_and_any_cut_is_truncated(tmp_path):
    """Bytes after the EOI marker (a Raspberry Pi camera's appended raw Bayer data, an EXIF
    thumbnail's own EOI before the image) are fine; a file cut anywhere is 'truncated',
    for baseline, progressive and restart-marker JPEGs."""
    rng = np.random.default_rng(0)
    image = cv2.GaussianBlur(rng.integers(0, 256, (120, 160)).astype(np.uint8), (0, 0), 1.0)
    for params in ([], [cv2.IMWRITE_JPEG_PROGRESSIVE, 1], [cv2.IMWRITE_JPEG_RST_INTERVAL, 2]):
        data = cv2.imencode(".jpg", image, params)[1].tobytes()
        expected = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
        thumb = b"Exif\x00\x00" + cv2.imencode(".jpg", image[::4, ::4])[1].tobytes()
        exif = data[:2] + b"\xff\xe1" + (len(thumb) + 2).to_bytes(2, "big") + thumb + data[2:]
        for name, blob in (("raw.jpg", data + rng.integers(0, 256, 50_000).astype(np.uint8).tobytes()),
                           ("exif.jpg", exif)):
            (tmp_path / name).write_bytes(blob)
            np.testing.assert_array_equal(read_image(tmp_path / name), expected)
        for cut in (0.2, 0.5, 0.9, 0.99):
            (tmp_path / "cut.jpg").write_bytes(exif[: int(len(exif) * cut)])
            with pytest.raises(VisionError, match="truncated JPEG"):
                read_image(tmp_path / "cut.jpg")


def test_folder_problems_are_one_clear_error(flight, tmp_path):
    root, _ = flight
    for f in (root / "images").iterdir():
        f.unlink()
    with pytest.raises(VisionError, match="no usable image.*6 missing"):
        detect_flight(root, workers=1, progress=False)
    (root / "images").rmdir()
    with pytest.raises(VisionError, match="no images folder"):
        detect_flight(root, workers=1, progress=False)


def test_shipped_config_equals_the_defaults():
    from fgloc.vision.pipeline import PipelineConfig, load_detector_config

    assert load_detector_config() == (DetectorConfig(), PipelineConfig())


def test_cli_detect(flight, capsys):
    root, _ = flight
    assert cli_main(["detect", str(root), "--workers", "2", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "detect: detections:" in out and "6 used" in out
    assert cli_main(["detect", str(root / "nowhere"), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("fgloc: error:") and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_end_to_end_rendered_flight_through_detection_and_smoother(tmp_path, capsys):
    """Issue 7 item 8: a rendered flight, detected from its images and smoothed, is within
    1.5x the position RMSE of the same flight smoothed from the simulator's own detections."""
    from fgloc.flight import read_flight
    from fgloc.graph import load_smoother_config, smooth
    from fgloc.sim import simulate, write_simulation
    from fgloc.vision.render import render_flight

    sim = load_sim_config()
    sim = replace(sim, frame_rate=2.5, camera=replace(sim.camera, resolution_scale=0.3),
                  layout=replace(sim.layout, n_landmarks=5))
    result = simulate(sim, seed=4)
    direct, imaged = tmp_path / "direct", tmp_path / "imaged"
    write_simulation(result, direct)
    write_simulation(result, imaged)
    (imaged / "detections.csv").unlink()
    render_flight(result, imaged, RenderConfig(), rng=4, progress=False)
    # `fgloc smooth` on a flight with images/ but no detections.csv detects first (item 7)
    assert cli_main(["smooth", str(imaged), "--no-progress", "--no-plots", "--out", str(tmp_path / "out")]) == 0
    path = imaged / "detections.csv"
    assert path.is_file() and detections_are_current(imaged) is True
    mtime = path.stat().st_mtime_ns
    assert ensure_detections(imaged, progress=False) == path and path.stat().st_mtime_ns == mtime
    # `fgloc ukf` too: one image changed -> that frame detected again, the others reused
    frames = sorted((imaged / "images").iterdir())
    st = frames[0].stat()
    os.utime(frames[0], ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    capsys.readouterr()
    assert cli_main(["ukf", str(imaged), "--no-progress", "--no-plots", "--out", str(tmp_path / "ukf")]) == 0
    assert f"({len(frames) - 1} from the cache)" in capsys.readouterr().err
    assert detections_are_current(imaged) is True
    cfg = load_smoother_config()
    rmse = {}
    for name, root in (("direct", direct), ("imaged", imaged)):
        flight = read_flight(root)
        traj = smooth(flight, cfg, progress=False)
        err = traj.p_L - flight.groundtruth.p_L
        rmse[name] = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1))))
    n_direct = len(read_detections(direct / "detections.csv").frame)
    n_imaged = len(read_detections(path).frame)
    assert n_imaged >= 0.99 * n_direct
    print(f"position RMSE: {rmse}, rows: direct {n_direct}, imaged {n_imaged}")
    assert rmse["imaged"] <= 1.5 * rmse["direct"], rmse
    assert rmse["direct"] < 0.2


def test_bad_detector_config_is_a_config_error(tmp_path):
    from fgloc.errors import ConfigError
    from fgloc.vision.pipeline import load_detector_config

    bad = tmp_path / "det.yaml"
    bad.write_text("detector:\n  candidate_max_width: 10\n")
    with pytest.raises(ConfigError, match="candidate_max_width"):
        load_detector_config(bad)
    bad.write_text("detector:\n  no_such_key: 1\n")
    with pytest.raises(ConfigError, match="no_such_key"):
        load_detector_config(bad)


def test_ids_not_in_landmarks_yaml_are_logged_counted_and_not_used(flight, caplog):
    from fgloc.flight import LandmarkMap, read_landmarks

    root, truth = flight
    full = read_landmarks(root / "landmarks.yaml")
    seen = {lid for corners in truth.values() for lid in corners}
    drop = min(seen)
    write_landmarks(LandmarkMap(full.square_size, full.squares, full.id_bits,
                                tuple(lm for lm in full.landmarks if lm.id != drop)), root / "landmarks.yaml")
    with caplog.at_level(logging.WARNING, logger="fgloc.vision.pipeline"):
        report = detect_flight(root, workers=1, progress=False)
    assert report.unknown_ids.get(drop, 0) >= 1
    assert f"landmark id {drop} seen" in caplog.text
    assert drop not in set(read_detections(root / "detections.csv").landmark_id.tolist())
