"""Camera calibration on OpenCV's own 13 sample photos (9x6 inner corners, 25 mm squares),
checked against a direct cv2.calibrateCamera and OpenCV's published result, plus bad input."""
from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest

from fgloc.cli import main as cli_main
from fgloc.errors import VisionError
from fgloc.flight import read_camera
from fgloc.vision.calibration import (calibrate_images, expand_images, parse_pattern, report_lines,
                                      write_calibration)


@pytest.fixture(scope="module")
def photos(shared_data):
    files = sorted((shared_data / "opencv-calibration").glob("left*.jpg"))
    assert len(files) == 13
    return files


@pytest.fixture(scope="module")
def result(photos):
    return calibrate_images(str(photos[0].parent / "left*.jpg"), (9, 6), 0.025, progress=False)


def _direct_calibration(files, flags=0):
    """The OpenCV tutorial, written out here independently."""
    obj = np.zeros((54, 3), np.float32)
    obj[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
    objpoints, imgpoints = [], []
    for f in files:
        gray = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        ok, c = cv2.findChessboardCorners(gray, (9, 6), None)
        if ok:
            c = cv2.cornerSubPix(gray, c, (11, 11), (-1, -1),
                                 (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001))
            objpoints.append(obj)
            imgpoints.append(c)
    return cv2.calibrateCameraExtended(objpoints, imgpoints, gray.shape[::-1], None, None, flags=flags)


def test_matches_opencv_direct_and_published(result, photos):
    rms, K, dist, _r, _t, std_in, _se, per_view = _direct_calibration(photos, cv2.CALIB_FIX_K3)
    cam = result.camera
    assert cam.dist[4] == 0.0 and not result.fit_k3          # k3 off by default
    assert cam.image_size == (640, 480)
    assert len(result.views) == 13 and not result.not_found and not result.skipped
    assert result.rms == pytest.approx(rms, abs=0.01)
    np.testing.assert_allclose(cam.K, K, rtol=2e-3, atol=0.5)
    np.testing.assert_allclose(cam.dist, dist.ravel()[:5], atol=0.02)
    # per-view errors: the same figures calibrateCameraExtended reports
    np.testing.assert_allclose([e for _, e in result.views], per_view.ravel(), rtol=0.02, atol=0.01)
    # and the intrinsics' 1-sigma, the smoother's lens prior (printed with the report)
    np.testing.assert_allclose(result.intrinsics_sigma, np.ravel(std_in)[:8], rtol=0.05, atol=1e-6)
    assert 0 < result.intrinsics_sigma[0] < 5 and any("1-sigma fx fy cx cy" in line for line in report_lines(result))
    # OpenCV's published numbers for this sample set
    assert 0.3 < result.rms < 0.5
    assert cam.K[0, 0] == pytest.approx(536, abs=3) and cam.K[1, 1] == pytest.approx(536, abs=3)
    assert cam.K[0, 2] == pytest.approx(342, abs=3) and cam.K[1, 2] == pytest.approx(235, abs=3)
    # left02 is the worst view (the board at the image edge)
    worst = max(result.views, key=lambda v: v[1])
    assert worst[0].name == "left02.jpg"
    assert set(result.outliers) <= {p for p, e in result.views if e > 2 * np.median(per_view)}


def test_fit_k3_matches_opencv_default(photos):
    res = calibrate_images(str(photos[0].parent / "left*.jpg"), (9, 6), 0.025, progress=False, fit_k3=True)
    rms, K, dist, *_ = _direct_calibration(photos)
    assert res.fit_k3 and res.rms == pytest.approx(rms, abs=0.01)
    np.testing.assert_allclose(res.camera.dist, dist.ravel()[:5], atol=0.02)
    np.testing.assert_allclose(res.camera.K, K, rtol=2e-3, atol=0.5)


def test_equidistant_model_matches_cv2_fisheye(photos, tmp_path):
    res = calibrate_images(str(photos[0].parent / "left*.jpg"), (9, 6), 0.025, progress=False, model="equidistant")
    cam = res.camera
    assert cam.distortion_model == "equidistant" and cam.dist.shape == (4,)
    # independent: cv2.fisheye.calibrate on corners found by the tutorial code above
    obj = np.zeros((54, 1, 3), np.float64)
    obj[:, 0, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
    imgs = [c.reshape(-1, 1, 2).astype(np.float64) for c in res.corners]
    rms, K, D, _r, _t = cv2.fisheye.calibrate([obj] * len(imgs), imgs, (640, 480), None, None,
                                             flags=cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW,
                                             criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12))
    np.testing.assert_allclose(cam.K, K, rtol=1e-6)
    np.testing.assert_allclose(cam.dist, D.ravel(), rtol=1e-4)
    # per-view RMS recomputed with OpenCV's fisheye projection
    assert 0.1 < res.rms < 1.0
    path = write_calibration(res, tmp_path / "fish.yaml")
    assert read_camera(path).distortion_model == "equidistant"


def test_outlier_view_is_named(photos, tmp_path):
    """A view whose corners were moved by 3 px (as a bad detection would) stands out."""
    res = calibrate_images(str(photos[0].parent / "left*.jpg"), (9, 6), 0.025, progress=False)
    assert photos[6].name not in {p.name for p in res.outliers}
    from fgloc.vision import calibration as cal
    real_find = cal.find_board

    def shaky(gray, pattern):
        c = real_find(gray, pattern)
        if c is not None and abs(float(gray.mean()) - shaky.target) < 1e-9:
            c = c + np.random.default_rng(0).normal(0, 3.0, c.shape).astype(np.float32)
        return c
    shaky.target = float(cv2.imread(str(photos[6]), cv2.IMREAD_GRAYSCALE).mean())
    cal.find_board = shaky
    try:
        bad = calibrate_images(str(photos[0].parent / "left*.jpg"), (9, 6), 0.025, progress=False)
    finally:
        cal.find_board = real_find
    assert photos[6].name in {p.name for p in bad.outliers}
    lines = report_lines(bad)
    assert any(photos[6].name in line and "outlier" in line for line in lines)


def test_writes_the_spec_camera_yaml_with_the_report(result, tmp_path):
    path = write_calibration(result, tmp_path / "camera.yaml")
    cam = read_camera(path)
    np.testing.assert_allclose(cam.K, result.camera.K, rtol=1e-12)
    np.testing.assert_allclose(cam.dist, result.camera.dist, rtol=1e-12)
    assert cam.image_size == (640, 480)
    text = path.read_text()
    assert f"# RMS reprojection error: {result.rms:.4f} px" in text
    assert "#   left14.jpg:" in text
    assert report_lines(result)[1].startswith("RMS reprojection error")


def test_bad_images_are_skipped_and_counted(photos, tmp_path):
    for f in photos[:3]:
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "empty.jpg").write_bytes(b"")
    (tmp_path / "text.jpg").write_text("not an image")
    cv2.imwrite(str(tmp_path / "blank.jpg"), np.full((480, 640), 128, np.uint8))          # no board
    cv2.imwrite(str(tmp_path / "small.jpg"), np.full((240, 320), 128, np.uint8))          # other size
    data = photos[0].read_bytes()
    (tmp_path / "truncated.jpg").write_bytes(data[: len(data) // 2])                     # cut-off file
    res = calibrate_images([str(tmp_path / "left*.jpg"), tmp_path / "empty.jpg", tmp_path / "text.jpg",
                            tmp_path / "blank.jpg", tmp_path / "small.jpg", tmp_path / "truncated.jpg",
                            tmp_path / "missing.jpg"], (9, 6), 0.025, progress=False)
    assert [p.name for p, _ in res.views] == [f.name for f in photos[:3]]
    assert {p.name for p in res.not_found} == {"blank.jpg"}
    assert {p.name for p, _ in res.skipped} == {"empty.jpg", "text.jpg", "small.jpg", "truncated.jpg", "missing.jpg"}
    reasons = dict((p.name, why) for p, why in res.skipped)
    assert "320x240" in reasons["small.jpg"] and "empty" in reasons["empty.jpg"]
    assert "truncated JPEG" in reasons["truncated.jpg"] and "not found" in reasons["missing.jpg"]


def test_no_usable_image_is_one_clear_error(tmp_path, capsys):
    (tmp_path / "a.jpg").write_text("x")
    cv2.imwrite(str(tmp_path / "b.png"), np.zeros((50, 50), np.uint8))
    with pytest.raises(VisionError, match="at least 3 images"):
        calibrate_images([tmp_path / "a.jpg", tmp_path / "b.png"], progress=False)
    with pytest.raises(VisionError, match="no file matches"):
        expand_images(str(tmp_path / "*.tif"))
    with pytest.raises(VisionError, match="pattern"):
        parse_pattern("9by6")
    assert cli_main(["calibrate", str(tmp_path / "*.jpg"), "--out", str(tmp_path / "cam.yaml")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("fgloc: error:") and "at least 3" in err[-1]
    assert not (tmp_path / "cam.yaml").exists()


def test_cli_with_a_quoted_glob(photos, tmp_path, capsys):
    out = tmp_path / "camera.yaml"
    files = [str(f) for f in photos[:5]]
    assert cli_main(["calibrate", *files, "--pattern", "9x6", "--square", "0.025", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "RMS reprojection error" in printed and "left05.jpg" in printed
    assert read_camera(out).image_size == (640, 480)
    fig = tmp_path / "camera.png"
    assert fig.stat().st_size > 10_000 and fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
