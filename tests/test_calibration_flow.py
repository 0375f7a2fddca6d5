"""From calibration to flight without copying numbers by hand: ``fgloc calibrate`` writes
``pixel_sigma`` and ``intrinsics_sigma`` (spec v3) into camera.yaml, the smoother takes that
sigma as its lens prior, ``fgloc smooth`` writes the refined lens back as a camera.yaml; a
larger board than ``--pattern`` is refused."""
from __future__ import annotations

import json
import re
from dataclasses import replace

import cv2
import numpy as np
import pytest

from fgloc.camera import INTRINSICS
from fgloc.cli import main
from fgloc.errors import FlightFormatError
from fgloc.flight import read_camera, write_camera
from fgloc.graph import load_smoother_config
from tests.conftest import SHARED_DATA

CALIB = SHARED_DATA / "opencv-calibration"


def _photos():
    if not CALIB.is_dir():
        pytest.skip(f"shared data {CALIB} is not present")
    return str(CALIB / "left*.jpg")


def test_calibrate_writes_its_rms_and_the_lens_sigma_into_camera_yaml(tmp_path, capsys):
    from fgloc.vision.calibration import board_points, calibrate_images

    out = tmp_path / "camera.yaml"
    assert main(["calibrate", _photos(), "--pattern", "9x6", "--square", "0.025", "--out", str(out),
                 "--no-progress"]) == 0
    printed = float(re.search(r"RMS reprojection error: ([\d.]+) px", capsys.readouterr().out).group(1))
    cam = read_camera(out)
    assert cam.pixel_sigma == pytest.approx(printed, abs=5e-5)
    # independently: OpenCV's own calibration of the same corners
    res = calibrate_images(_photos(), (9, 6), 0.025)
    obj = board_points((9, 6), 0.025)
    rms, K, dist, _, _, std, _, _ = cv2.calibrateCameraExtended(
        [obj.reshape(-1, 1, 3)] * len(res.corners), [c.reshape(-1, 1, 2).astype(np.float32) for c in res.corners],
        tuple(cam.image_size), None, None, flags=cv2.CALIB_FIX_K3)
    assert cam.pixel_sigma == pytest.approx(rms, rel=1e-6)
    std = np.asarray(std, float).ravel()
    np.testing.assert_allclose(cam.intrinsics_sigma[:8], std[:8], rtol=1e-6)
    assert cam.intrinsics_sigma[8] == 0.0                         # k3 held at 0 by the calibration
    assert 0.3 < cam.intrinsics_sigma[0] < 3.0                    # fx known to about a pixel from 13 views


def test_calibrate_refuses_a_pattern_smaller_than_the_board(tmp_path, capsys):
    out = tmp_path / "camera.yaml"
    assert main(["calibrate", _photos(), "--pattern", "8x6", "--square", "0.025", "--out", str(out),
                 "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("fgloc: error:") and ".jpg" in err and "give --pattern 9x6" in err
    assert not out.exists()


def _camera(**kw):
    from fgloc.flightdata import Camera
    return Camera(image_size=(640, 480), K=np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]]),
                  dist=np.array([-0.1, 0.01, 0.0, 0.0, 0.0]), R_body_camera=np.eye(3), t_body_camera=np.zeros(3),
                  **kw)


def test_intrinsics_sigma_round_trip_and_bad_values_named(tmp_path):
    sigma = np.array([0.8, 0.9, 1.0, 1.1, 0.004, 0.01, 0.0002, 0.0003, 0.0])
    p = write_camera(_camera(intrinsics_sigma=sigma, pixel_sigma=0.4), tmp_path / "camera.yaml")
    back = read_camera(p)
    np.testing.assert_array_equal(back.intrinsics_sigma, sigma)
    assert read_camera(write_camera(_camera(), tmp_path / "plain.yaml")).intrinsics_sigma is None
    text = p.read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("0.0002,", "-0.0002,"))
    with pytest.raises(FlightFormatError, match=r"bad.yaml.*intrinsics_sigma.*dist.*>= 0"):
        read_camera(bad)
    bad.write_text(text.replace("K: [0.8, 0.9, 1.0, 1.1]", "K: [0.8, 0.9, 1.0]"))
    with pytest.raises(FlightFormatError, match=r"bad.yaml.*intrinsics_sigma.*K.*4"):
        read_camera(bad)


@pytest.fixture(scope="module")
def real_flight(tmp_path_factory):
    from fgloc.sim import load_sim_config, simulate, write_simulation
    from fgloc.sim.world import load_world
    cfg = replace(load_sim_config(), duration=14.0)
    root = tmp_path_factory.mktemp("lens") / "flight"
    write_simulation(simulate(cfg, seed=5, world=load_world("real")), root)
    return root


def test_the_smoother_takes_camera_yamls_lens_sigma_and_writes_the_refined_lens(real_flight, capsys):
    configured = np.asarray(load_smoother_config().calibration.intrinsics.prior_sigma)
    assert main(["smooth", str(real_flight), "--no-progress", "--no-plots"]) == 0
    out = real_flight / "out" / "smoother-batch"
    cal = json.loads((out / "summary.json").read_text())["calibration"]
    np.testing.assert_allclose([cal["intrinsics_prior_sigma"][k] for k in INTRINSICS], configured)
    # the refined lens as a camera.yaml the readers accept, its sigma the posterior
    refined = read_camera(out / "camera_refined.yaml")
    lens = [cal["intrinsics"][k] for k in INTRINSICS]
    np.testing.assert_allclose([refined.K[0, 0], refined.K[1, 1], refined.K[0, 2], refined.K[1, 2]], lens[:4])
    np.testing.assert_allclose(refined.dist[:4], lens[4:])
    np.testing.assert_allclose(refined.intrinsics_sigma[:8], [cal["intrinsics_sigma"][k] for k in INTRINSICS])
    original = read_camera(real_flight / "camera.yaml")
    np.testing.assert_array_equal(refined.R_body_camera, original.R_body_camera)
    assert refined.image_size == original.image_size
    assert main(["smooth", str(real_flight), "--no-progress", "--no-plots"]) == 0    # its own folder: replaced

    # camera.yaml with the calibration's own sigma, far tighter than the config's: it is the prior
    tight = configured / 50.0
    write_camera(replace(original, intrinsics_sigma=np.r_[tight, 0.0]), real_flight / "camera.yaml")
    try:
        assert main(["smooth", str(real_flight), "--no-progress", "--no-plots", "--out",
                     str(real_flight / "out" / "tight")]) == 0
    finally:
        write_camera(original, real_flight / "camera.yaml")
    cal = json.loads((real_flight / "out" / "tight" / "summary.json").read_text())["calibration"]
    prior = np.array([cal["intrinsics_prior_sigma"][k] for k in INTRINSICS])
    post = np.array([cal["intrinsics_sigma"][k] for k in INTRINSICS])
    np.testing.assert_allclose(prior, tight)
    assert np.all(post <= prior * (1 + 1e-9)) and np.all(post > 0.9 * prior)   # a flight adds little to it
