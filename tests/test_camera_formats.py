"""camera.yaml to and from ROS camera_info, OpenCV FileStorage and Kalibr camchains: hand-written
files in each tool's layout, round trips to 1e-9, OpenCV's own reader on the export."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml

from fgloc.camera_formats import export_camera, import_camera
from fgloc.cli import main
from fgloc.errors import FlightFormatError
from fgloc.flight import Camera, read_camera, write_camera
from fgloc.frames import rot_x, rot_y, rot_z

K = np.array([[612.3456789, 0.0, 320.123456], [0.0, 611.987654, 241.5], [0.0, 0.0, 1.0]])


def _camera(model="plumb_bob"):
    dist = np.array([-0.2812, 0.0734, 0.00121, -0.00043, -0.0081]) if model == "plumb_bob" else \
        np.array([-0.0123, 0.0045, -0.0031, 0.00071])
    R = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]) @ rot_x(0.013) @ rot_y(-0.021) @ rot_z(0.4)
    return Camera(image_size=(640, 480), K=K, dist=dist, R_body_camera=R, t_body_camera=np.array([0.05, -0.012, -0.03]),
                  distortion_model=model)


def _same(a: Camera, b: Camera, tol=1e-9):
    assert a.image_size == b.image_size and a.distortion_model == b.distortion_model
    np.testing.assert_allclose(b.K, a.K, atol=tol, rtol=0)
    np.testing.assert_allclose(b.dist, a.dist, atol=tol, rtol=0)
    np.testing.assert_allclose(b.R_body_camera, a.R_body_camera, atol=tol, rtol=0)
    np.testing.assert_allclose(b.t_body_camera, a.t_body_camera, atol=tol, rtol=0)


@pytest.mark.parametrize("fmt,suffix", [("ros", ".yaml"), ("opencv", ".yml"), ("opencv", ".xml"), ("kalibr", ".yaml")])
@pytest.mark.parametrize("model", ["plumb_bob", "equidistant"])
def test_round_trip_keeps_K_dist_and_mounting(tmp_path, fmt, suffix, model):
    cam = _camera(model)
    if fmt == "kalibr" and model == "plumb_bob":
        cam = Camera(**{**cam.__dict__, "dist": np.r_[cam.dist[:4], 0.0]})     # radtan has no k3
    p = export_camera(cam, fmt, tmp_path / f"c{suffix}", time_offset=0.0123)
    back = import_camera(p)                                     # the format recognised from the contents
    _same(cam, back.camera)
    if fmt == "kalibr":
        assert back.time_offset == 0.0123


def test_opencv_export_read_by_cv2_filestorage(tmp_path):
    cam = _camera()
    p = export_camera(cam, "opencv", tmp_path / "calib.yaml")
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(fs.getNode("camera_matrix").mat(), K, atol=1e-12)
    np.testing.assert_allclose(fs.getNode("distortion_coefficients").mat().ravel(), cam.dist, atol=1e-12)
    assert int(fs.getNode("image_width").real()) == 640 and fs.getNode("distortion_model").string() == "plumb_bob"
    fs.release()


def test_opencv_calibration_sample_file(tmp_path):
    """The layout OpenCV's samples/cpp/calibration.cpp writes (extra keys ignored)."""
    p = tmp_path / "out_camera_data.yml"
    p.write_text("""%YAML:1.0
---
calibration_time: "Wed Dec 16 03:00:00 2026"
nframes: 13
image_width: 640
image_height: 480
board_width: 9
board_height: 6
square_size: 2.5e-02
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.3591573396163199e+02, 0., 3.4228315473308373e+02, 0.,
       5.3591573396163199e+02, 2.3557082909788173e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -2.6637260909660682e-01, -3.8588898922304653e-02,
       1.7831947042852964e-03, -2.8122100441115472e-04,
       2.3839153080878486e-01 ]
avg_reprojection_error: 3.9259098975581364e-01
""")
    res = import_camera(p)
    assert res.camera.distortion_model == "plumb_bob" and res.camera.image_size == (640, 480)
    assert res.camera.K[0, 0] == 5.3591573396163199e+02 and res.camera.dist[4] == 2.3839153080878486e-01
    assert not res.has_mounting and any("thesis mounting" in n for n in res.notes)
    np.testing.assert_array_equal(res.camera.R_body_camera, [[0, 1, 0], [1, 0, 0], [0, 0, -1]])


def test_ros_layouts(tmp_path):
    ost = tmp_path / "ost.yaml"
    ost.write_text("""image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [612.34, 0, 320.1, 0, 611.9, 241.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.28, 0.07, 0.001, -0.0004, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [612.34, 0, 320.1, 0, 0, 611.9, 241.5, 0, 0, 0, 1, 0]
""")
    a = import_camera(ost).camera
    assert a.K[1, 2] == 241.5 and a.dist.tolist() == [-0.28, 0.07, 0.001, -0.0004, 0.0]
    msg1 = tmp_path / "info1.yaml"      # rostopic echo of sensor_msgs/CameraInfo, ROS 1, no distortion_model
    msg1.write_text("header: {seq: 1, stamp: {secs: 0, nsecs: 0}, frame_id: cam}\nheight: 480\nwidth: 640\n"
                    "D: [-0.28, 0.07, 0.001, -0.0004, 0.0]\nK: [612.34, 0.0, 320.1, 0.0, 611.9, 241.5, 0.0, 0.0, 1.0]\n"
                    "R: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nP: [612.34, 0, 320.1, 0, 0, 611.9, 241.5, 0, 0, 0, 1, 0]\n")
    b = import_camera(msg1)
    assert any("no distortion_model" in n for n in b.notes)
    np.testing.assert_array_equal(b.camera.K, a.K)
    np.testing.assert_array_equal(b.camera.dist, a.dist)
    msg2 = tmp_path / "info2.yaml"      # ROS 2, lower case, fisheye
    msg2.write_text("height: 480\nwidth: 640\ndistortion_model: equidistant\nd: [0.01, -0.002, 0.0003, 0.0]\n"
                    "k: [300.0, 0.0, 320.0, 0.0, 300.0, 240.0, 0.0, 0.0, 1.0]\n")
    c = import_camera(msg2).camera
    assert c.distortion_model == "equidistant" and c.dist.tolist() == [0.01, -0.002, 0.0003, 0.0]


def test_kalibr_camchain_mounting_and_timeshift(tmp_path):
    p = tmp_path / "camchain-imucam.yaml"
    T = [[0.0, -1.0, 0.0, 0.02], [1.0, 0.0, 0.0, -0.01], [0.0, 0.0, 1.0, 0.05], [0.0, 0.0, 0.0, 1.0]]
    p.write_text(yaml.safe_dump({"cam0": {
        "camera_model": "pinhole", "intrinsics": [461.6, 460.3, 363.0, 248.1],
        "distortion_model": "equidistant", "distortion_coeffs": [-0.0025, 0.0106, -0.0089, 0.0029],
        "resolution": [752, 480], "T_cam_imu": T, "timeshift_cam_imu": -0.0167, "rostopic": "/cam0/image_raw",
        "cam_overlaps": []}}))
    res = import_camera(p, imu_frame="frd")
    cam = res.camera
    assert cam.distortion_model == "equidistant" and res.time_offset == -0.0167
    np.testing.assert_allclose(cam.K, [[461.6, 0, 363.0], [0, 460.3, 248.1], [0, 0, 1]])
    # by hand: p_IMU = R^T (p_C - t) for T = [R t]; the IMU frame is FRD; B is FLU (y, z flipped)
    R, t = np.array(T)[:3, :3], np.array(T)[:3, 3]
    v_C = np.array([0.3, -0.2, 1.0])
    p_frd = R.T @ (v_C - t)
    p_flu = p_frd * [1, -1, -1]
    np.testing.assert_allclose(cam.R_body_camera @ v_C + cam.t_body_camera, p_flu, atol=1e-12)
    # by default the IMU frame is ROS's REP-103 (x forward, y left, z up): B itself
    rep = import_camera(p).camera
    np.testing.assert_allclose(rep.R_body_camera @ v_C + rep.t_body_camera, p_frd, atol=1e-12)


def test_kalibr_import_says_which_way_the_camera_looks(tmp_path, capsys):
    """A downward camera in a REP-103 IMU frame (camera z = -z_IMU): read as REP-103 it looks
    down; read as FRD it looks up, and the import warns."""
    p = tmp_path / "camchain.yaml"
    T = [[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    p.write_text(yaml.safe_dump({"cam0": {
        "camera_model": "pinhole", "intrinsics": [461.6, 460.3, 363.0, 248.1], "distortion_model": "radtan",
        "distortion_coeffs": [0.0, 0.0, 0.0, 0.0], "resolution": [752, 480], "T_cam_imu": T}}))
    assert main(["camera", "import", str(p), "--out", str(tmp_path / "down.yaml")]) == 0
    out, err = capsys.readouterr()
    assert "0.0 deg from straight down" in out and "warning" not in err
    np.testing.assert_allclose(read_camera(tmp_path / "down.yaml").R_body_camera[:, 2], [0, 0, -1], atol=1e-12)
    assert main(["camera", "import", str(p), "--out", str(tmp_path / "up.yaml"), "--imu-frame", "frd"]) == 0
    out, err = capsys.readouterr()
    assert "180.0 deg from straight down" in out
    assert "warning" in err and "looks up" in err and "--imu-frame flu" in err


def test_cli_import_export_and_bad_files(tmp_path, capsys):
    cam_yaml = write_camera(_camera("equidistant"), tmp_path / "camera.yaml")
    out = tmp_path / "cam.xml"
    assert main(["camera", "export", str(cam_yaml), "--format", "opencv", "--out", str(out)]) == 0
    assert main(["camera", "import", str(out), "--out", str(tmp_path / "back.yaml")]) == 0
    _same(read_camera(cam_yaml), read_camera(tmp_path / "back.yaml"))
    kal = tmp_path / "chain.yaml"
    assert main(["camera", "export", str(cam_yaml), "--format", "kalibr", "--out", str(kal), "--time-offset", "0.25"]) == 0
    capsys.readouterr()
    assert main(["camera", "import", str(kal), "--out", str(tmp_path / "k.yaml")]) == 0
    assert "time_offset: 0.25" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text("width: 640\nheight: 480\ndistortion_model: kannala_brandt\nK: [1, 0, 1, 0, 1, 1, 0, 0, 1]\nD: [0, 0, 0, 0]\n")
    assert main(["camera", "import", str(bad), "--out", str(tmp_path / "x.yaml")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.yaml" in err and "kannala_brandt" in err
    assert not (tmp_path / "x.yaml").exists()
    with pytest.raises(FlightFormatError, match=r"k5.yaml: cam0.distortion_coeffs: expected 4 numbers"):
        (tmp_path / "k5.yaml").write_text(yaml.safe_dump({"cam0": {
            "intrinsics": [1, 1, 1, 1], "distortion_model": "equidistant", "distortion_coeffs": [0, 0, 0, 0, 0],
            "resolution": [4, 4]}}))
        import_camera(tmp_path / "k5.yaml")
    (tmp_path / "other.yaml").write_text("foo: 1\n")
    with pytest.raises(FlightFormatError, match="other.yaml: not a ROS camera_info"):
        import_camera(tmp_path / "other.yaml")
