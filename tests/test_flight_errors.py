"""Strict validation: each kind of bad input raises FlightFormatError whose message names the
file, the line number or key, and what was expected; the CLI prints it as one line, exit 1."""
from __future__ import annotations

import re
import sys
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fgloc import flight as fl
from fgloc.cli import main
from fgloc.errors import FglocError, FlightFormatError
from tests.foreign_flight import write_foreign_flight
from tests.test_flight_roundtrip import make_flight


@pytest.fixture
def folder(tmp_path):
    fl.write_flight(make_flight(tmp_path), tmp_path)
    return tmp_path


def edit_line(path: Path, lineno: int, new: str | None):
    lines = path.read_text().split("\n")
    if new is None:
        del lines[lineno - 1]
    else:
        lines[lineno - 1] = new
    path.write_text("\n".join(lines))


def edit_cell(path: Path, lineno: int, column: str, value: str):
    lines = path.read_text().split("\n")
    j = lines[0].split(",").index(column)
    cells = lines[lineno - 1].split(",")
    cells[j] = value
    lines[lineno - 1] = ",".join(cells)
    path.write_text("\n".join(lines))


def raises(fn, *args, match):
    with pytest.raises(FlightFormatError) as info:
        fn(*args)
    msg = str(info.value)
    assert re.search(match, msg), msg
    return msg


# --------------------------------------------------------------------------- CSV files
@pytest.mark.parametrize("value,expect", [("nan", "expected a finite number, got 'nan'"),
                                          ("inf", "expected a finite number, got 'inf'"),
                                          ("1e400", "number out of range"),
                                          ("fast", "expected a finite number, got 'fast'"),
                                          ("", "expected a finite number, got ''"),
                                          ("1_000", "expected a finite number")])
def test_telemetry_bad_cell_names_file_line_and_column(folder, value, expect):
    p = folder / "telemetry.csv"
    edit_cell(p, 4, "vn", value)
    msg = raises(fl.read_telemetry, p, match=re.escape(f"{p}: line 4, column 'vn': {expect}"))
    assert "\n" not in msg


def test_latlon_in_degrees_is_refused_naming_line_and_column(folder):
    # spec section 1: radians unless the column name says otherwise; 47.4 (degrees) is no latitude in radians
    p = folder / "telemetry.csv"
    edit_cell(p, 5, "lat", "47.4")
    raises(fl.read_telemetry, p, match=re.escape(f"{p}: line 5, column 'lat': lat = 47.4 is not in radians "
                                                 "(|lat| <= 1.5708)"))
    edit_cell(p, 5, "lat", "1.5707963267948966")                  # the pole is fine
    edit_cell(p, 3, "lon", "-8.5")
    raises(fl.read_telemetry, p, match=re.escape(f"{p}: line 3, column 'lon': lon = -8.5 is not in radians "
                                                 "(|lon| <= 6.28319)"))
    edit_cell(p, 3, "lon", "6.2")
    assert fl.read_telemetry(p).lla[1, 1] == 6.2                       # line 3 is data row 1


def test_missing_column_names_the_header_line(folder):
    p = folder / "telemetry.csv"
    edit_line(p, 1, p.read_text().split("\n")[0].replace(",vd", ",v_down"))
    raises(fl.read_telemetry, p, match=re.escape(f"{p}: line 1: missing column(s) vd; expected a header with "
                                                 "t,vn,ve,vd,roll,pitch,yaw"))


@pytest.mark.parametrize("name,strict", [("telemetry.csv", True), ("frames.csv", True),
                                         ("groundtruth.csv", True), ("detections.csv", False)])
def test_time_going_backwards(folder, name, strict):
    p = folder / name
    lines = p.read_text().split("\n")
    if strict:           # a repeated time is already wrong
        edit_cell(p, 4, "t", lines[2].split(",")[lines[0].split(",").index("t")])
        raises(fl.read_flight, folder, match=rf"{name}: line 4, column 't': t = .* is not after .* on line 3; "
                                              r"expected strictly increasing t")
    else:
        edit_cell(p, 2, "t", "1e6")
        raises(fl.read_detections, p, match=rf"{name}: line 3, column 't': t = .* is not at or after 1000000.0 "
                                             r"on line 2; expected non-decreasing t")


def test_wrong_cell_count_and_crlf_and_comments(folder):
    p = folder / "frames.csv"
    edit_line(p, 3, "9,1.5")
    raises(fl.read_frames, p, match=re.escape(f"{p}: line 3: expected 3 comma-separated cells as in the header "
                                              "(line 1), got 2"))
    # comments and blank lines are skipped but still counted; CRLF is fine
    p.write_bytes(b"# made by hand\r\n\r\nframe,t,file\r\n0,0.5,a.png\r\n# gap\r\n1,0.25,b.png\r\n")
    raises(fl.read_frames, p, match=r"frames\.csv: line 6, column 't'")
    p.write_bytes(b"frame,t,file\r\n0,0.5,a.png\r1,0.7,b.png\r\n")
    raises(fl.read_frames, p, match=r"line 2: carriage return inside a line")


def test_frames_duplicates_and_bad_names(folder):
    p = folder / "frames.csv"
    p.write_text("frame,t,file\n0,0.1,a.png\n0,0.2,b.png\n")
    raises(fl.read_frames, p, match=r"line 3, column 'frame': duplicate frame 0 \(also line 2\)")
    p.write_text("frame,t,file\n0,0.1,a.png\n1,0.2,a.png\n")
    raises(fl.read_frames, p, match=r"line 3, column 'file': duplicate file 'a.png'")
    p.write_text("frame,t,file\n0,0.1,../secret.png\n")
    raises(fl.read_frames, p, match=r"line 2, column 'file': expected a file name inside images/")
    p.write_text("frame,t,file\n1.5,0.1,a.png\n")
    raises(fl.read_frames, p, match=r"line 2, column 'frame': expected an integer, got '1.5'")
    p.write_text("frame,t,file\n3.0,0.1,a.png\n")           # integral floats are integers
    assert fl.read_frames(p).frame.tolist() == [3]


def test_detections_checks(folder):
    p = folder / "detections.csv"
    text = p.read_text()
    edit_cell(p, 3, "landmark_id", "3")              # line 2 is landmark 3 of the same frame
    det = fl.read_detections(p)                      # spec v2: an id may appear twice in one frame
    assert np.sum((det.frame == 7) & (det.landmark_id == 3)) == 2
    p.write_text(text)
    edit_cell(p, 5, "z_c", "-0.5")
    raises(fl.read_detections, p, match=r"line 5, column 'z_c': expected z_c > 0")
    p.write_text(text)
    edit_cell(p, 2, "landmark_id", "-1")
    raises(fl.read_detections, p, match=r"line 2, column 'landmark_id': expected an integer >= 0")
    # partial corner columns
    lines = [",".join(c for k, c in enumerate(ln.split(",")) if k != 9) for ln in text.strip().split("\n")]
    p.write_text("\n".join(lines) + "\n")
    raises(fl.read_detections, p, match=r"line 1: corner columns come as complete pairs u0,v0..u11,v11; missing v1")


def test_detection_cross_checks_against_frames(folder):
    p = folder / "detections.csv"
    text = p.read_text()
    edit_cell(p, 4, "frame", "8")
    raises(fl.read_flight, folder, match=re.escape(f"{p}: line 4, column 'frame': frame 8 is not in frames.csv"))
    p.write_text(text)
    t_line2 = text.split("\n")[1].split(",")[1]
    for line in (2, 3):                      # both rows of frame 7
        edit_cell(p, line, "t", t_line2 + "1")      # a shift below the 1 ms tolerance is fine ...
    fl.read_flight(folder)
    for line in (2, 3):
        edit_cell(p, line, "t", repr(float(t_line2) - 0.01))        # ... 10 ms is not
    raises(fl.read_flight, folder, match=r"detections\.csv: line 2, column 't': t = .* but frames\.csv has frame 7")


def test_corner_count_must_match_the_board(folder):
    p = folder / "landmarks.yaml"
    p.write_text(p.read_text().replace("squares: [4, 5]", "squares: [5, 5]"))
    raises(fl.read_flight, folder, match=r"detections\.csv: line 1: 12 corner column pairs, but the 5x5 board "
                                        r"of landmarks\.yaml has 16 inner corners")


def test_groundtruth_partial_quaternion_and_norm(folder):
    p = folder / "groundtruth.csv"
    text = p.read_text()
    p.write_text("\n".join(",".join(ln.split(",")[:-1]) for ln in text.strip().split("\n")))
    raises(fl.read_groundtruth, p, match=r"line 1: orientation: columns qx,qy,qz,qw come all or none; missing qw")
    p.write_text(text)
    edit_cell(p, 3, "qw", "7")
    raises(fl.read_groundtruth, p, match=r"line 3: quaternion norm .*, expected a unit quaternion")


def test_frames_required_when_images_exist_and_images_must_exist(folder):
    (folder / "images").mkdir()
    for name in fl.read_frames(folder / "frames.csv").file[1:]:
        (folder / "images" / name).write_bytes(b"")
    # with detections.csv the estimators need no images: a missing one is the detector's to skip
    assert fl.read_flight(folder).detections is not None
    det = (folder / "detections.csv").read_bytes()
    (folder / "detections.csv").unlink()
    raises(fl.read_flight, folder, match=re.escape(f"{folder / 'frames.csv'}: line 2, column 'file': image "
                                                   f"'cam,0000.png' not found in {folder / 'images'}"))
    (folder / "detections.csv").write_bytes(det)
    (folder / "frames.csv").unlink()
    (folder / "detections.csv").unlink()
    raises(fl.read_flight, folder, match=r"frames\.csv: file not found \(required because .*images exists\)")


def test_missing_files(folder, tmp_path):
    (folder / "camera.yaml").unlink()
    raises(fl.read_flight, folder, match=re.escape(f"{folder / 'camera.yaml'}: file not found"))
    raises(fl.read_flight, tmp_path / "nowhere", match=r"nowhere: not a flight folder")
    fl.write_flight(make_flight(folder), folder)
    (folder / "telemetry.csv").unlink()
    raises(fl.read_flight, folder, match=r"no telemetry: expected telemetry\.csv, telemetry\.tlog or telemetry\.bin")


def test_file_override_must_exist(folder):
    (folder / "flight.yaml").write_text("files: {detections: pnp.csv}\n")
    raises(fl.read_flight, folder, match=re.escape(f"{folder / 'pnp.csv'}: not found (named by flight.yaml "
                                                   "files.detections)"))
    (folder / "flight.yaml").write_text("files: {telemetry: log.tlog}\n")
    raises(fl.read_flight, folder, match=re.escape(f"{folder / 'log.tlog'}: not found (named by flight.yaml "
                                                   "files.telemetry)"))


def test_estimator_output_readers(tmp_path):
    (tmp_path / "trajectory.csv").write_text("t,x,y,z,roll,pitch,yaw,sigma_x,sigma_y,sigma_z\n"
                                             "0.5,1,2,3,0,0,0,0.1,nan,0.3\n0.7,1,2,3,0,0,0,0.1,0.2,0.3\n")
    tr = fl.read_trajectory_csv(tmp_path / "trajectory.csv")      # no summary.json beside it
    assert tr.estimator == "unknown" and np.isnan(tr.o_la) and np.isnan(tr.position_sigma[0, 1])
    assert np.all(np.isnan(tr.attitude_sigma)) and tr.landmarks_in_view.tolist() == [0, 0]
    assert np.allclose(tr.R_L_B, np.eye(3)) and tr.position_sigma[1].tolist() == pytest.approx([0.1, 0.2, 0.3])
    (tmp_path / "summary.json").write_text('{"estimator": "ukf", "frames": 2}')
    raises(fl.read_trajectory_csv, tmp_path / "trajectory.csv",
           match=r"summary\.json: missing key\(s\) landmark_alignment_angle, landmark_alignment_sigma, "
                 r"frames_with_landmarks")
    (tmp_path / "summary.json").write_text('{"estimator": "ukf",\n "frames": }')
    raises(fl.read_summary, tmp_path / "summary.json", match=r"summary\.json: line 2: not valid JSON")
    (tmp_path / "t.tum").write_text("# t x y z qx qy qz qw\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 2\n")
    raises(fl.read_tum, tmp_path / "t.tum", match=r"t\.tum: line 3: quaternion norm 2, expected a unit quaternion")
    (tmp_path / "t.tum").write_text("1 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n")
    raises(fl.read_tum, tmp_path / "t.tum", match=r"line 2: t = 0\.5 is before 1\.0 on line 1")


def test_mavlink_log_dispatch(folder):
    """A .tlog is handed to fgloc.telemetry.read_log; whatever it makes of garbage is a
    FglocError (FlightFormatError 'unavailable' until that module exists)."""
    (folder / "telemetry.csv").unlink()
    (folder / "telemetry.tlog").write_bytes(b"\xfe\x09garbage" * 10)
    with pytest.raises(FglocError) as info:
        fl.read_flight(folder)
    assert "telemetry.tlog" in str(info.value)


# --------------------------------------------------------------------------- YAML files
@pytest.mark.parametrize("old,new,match", [
    ("0.0, 1296.0]", "1296.0]", r"line 2, key 'K\[0\]': expected a list of 3 numbers, got a list of 2"),
    ("K: [[", "K: [[1, 2, 3], [", r"line 2, key 'K': expected a 3x3 matrix \(a list of 3 lists\), got 4 rows"),
    ("dist: [", "dist: [0.1, ", r"line 3, key 'dist': expected a list of 4 or 5 or 8 or 12 or 14 numbers, got a list of 6"),
    ("R_body_camera: [[0.0, 1.0", "R_body_camera: [[0.0, 1.1",
     r"line 4, key 'R_body_camera': expected a rotation matrix \(orthonormal, det \+1\)"),
    ("R_body_camera: [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]", "R_body_camera: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]",
     r"line 4, key 'R_body_camera': expected a rotation matrix .* det = -1"),
    ("t_body_camera: [", "t_body_camera: [1, ", r"line 5, key 't_body_camera': expected a list of 3 numbers"),
    ("pixel_sigma:", "pixel_sgima:", r"line 6, key 'pixel_sgima': unknown key \(expected one of: image_size, K"),
    ("pixel_sigma: 0.5", "pixel_sigma: -1", r"line 6, key 'pixel_sigma': expected a positive number"),
    ("pixel_sigma: 0.5", "pixel_sigma: .nan", r"line 6, key 'pixel_sigma': expected a finite number, got nan"),
    ("image_size: [2592, 1944]", "image_size: [2592.5, 1944]", r"line 1, key 'image_size\[0\]': expected an integer"),
    ("image_size: [2592, 1944]", "image_size: [true, 1944]", r"line 1, key 'image_size\[0\]': expected a number, got True"),
    ("image_size: [2592", "image_size: [1" + "0" * 400, r"line 1, key 'image_size\[0\]': number out of range"),
    ("K: [[2571", "K: [[1" + "0" * 400, r"line 2, key 'K\[0\]\[0\]': expected a finite number, got inf"),
    ("0.0, 1296.0]", "'abc', 1296.0]", r"line 2, key 'K\[0\]\[1\]': expected a number, got 'abc'"),
])
def test_camera_yaml_errors(folder, old, new, match):
    p = folder / "camera.yaml"
    text = p.read_text()
    assert old in text
    p.write_text(text.replace(old, new, 1))
    raises(fl.read_camera, p, match=re.escape(str(p)) + ": " + match)


def test_camera_yaml_accepts_opencv_dist_lengths_and_defaults(folder):
    p = folder / "camera.yaml"
    text = p.read_text()
    p.write_text(text.replace("dist: [1.0e-05, -0.1234567890123, 1.5e-07, 0.0, 0.3]", "dist: [1e-05, 0, 0, 0]")
                 .replace("t_body_camera: [0.01, -0.02, 1.0e-17]\n", ""))
    cam = fl.read_camera(p)
    assert cam.dist.tolist() == [1e-05, 0.0, 0.0, 0.0, 0.0] and cam.t_body_camera.tolist() == [0.0, 0.0, 0.0]
    p.write_text(text.replace("dist: [", "dist: [0, 0, 0, "))
    assert len(fl.read_camera(p).dist) == 8


@pytest.mark.parametrize("old,new,match", [
    ("  - {id: 1, position: [1.0, 0.5, 0.0]", "  - {id: 1, position: [1.0, 0.5]",
     r"line 7, key 'landmarks\[1\]\.position': expected a list of 3 numbers, got a list of 2"),
    ("  - {id: 1,", "  - {id: 0,", r"line 7, key 'landmarks\[1\]\.id': duplicate landmark id 0 \(also landmarks\[0\]\)"),
    ("  - {id: 1,", "  - {id: 16,", r"line 7, key 'landmarks\[1\]\.id': id 16 does not fit in id_bits = 4"),
    ("  - {id: 1, position", "  - {ident: 1, position", r"line 7, key 'landmarks\[1\]\.ident': unknown key"),
    ("squares: [4, 5]", "squares: [4]", r"line 2, key 'squares': expected \[columns, rows\]"),
    ("square_size: 0.07", "square_size: 0", r"line 1, key 'square_size': expected a positive number"),
    ("id_bits: 4\n", "", r"missing key 'id_bits'"),
])
def test_landmarks_yaml_errors(folder, old, new, match):
    p = folder / "landmarks.yaml"
    text = p.read_text()
    assert old in text
    p.write_text(text.replace(old, new, 1))
    raises(fl.read_landmarks, p, match=re.escape(str(p)) + ": " + match)


def test_yaml_structure_errors(folder):
    p = folder / "camera.yaml"
    p.write_text("- 1\n- 2\n")
    raises(fl.read_camera, p, match=r"camera\.yaml: expected a mapping at the top level, got list")
    p.write_text("K: [[1, 0\nimage_size: 3\n")
    raises(fl.read_camera, p, match=r"camera\.yaml: line \d: not valid YAML")
    p.write_bytes(b"K: \xff\xfe\n")
    raises(fl.read_camera, p, match=r"camera\.yaml: line 1: not UTF-8 text")


def test_flight_yaml(folder):
    p = folder / "flight.yaml"
    p.write_text("name: hover\nfiles: {telemetry: t.csv, imgs: x}\n")
    raises(fl.read_flight_meta, p, match=r"line 2, key 'files\.imgs': unknown key \(expected one of: camera")
    p.write_text("name: hover\ntime_offset: soon\n")
    raises(fl.read_flight_meta, p, match=r"line 2, key 'time_offset': expected a number, got 'soon'")
    p.write_text("name: [1]\n")
    raises(fl.read_flight_meta, p, match=r"line 1, key 'name': expected a string")
    p.write_text("name: hover\ntime_offset: 1e-3\n")        # YAML 1.1 reads 1e-3 as a string
    meta = fl.read_flight_meta(p)
    assert meta.time_offset == 0.001 and meta.name == "hover"
    p.write_text("name: hover\npilot: me\n")                 # unknown keys are an error (spec section 2)
    raises(fl.read_flight_meta, p, match=r"line 2, key 'pilot': unknown key")
    p.write_text("name: hover\ntime_ofset: 0.3\n")
    raises(fl.read_flight_meta, p, match=r"line 2, key 'time_ofset': unknown key.*did you mean 'time_offset'")


def test_writers_refuse_what_readers_reject(tmp_path):
    f = make_flight(tmp_path)
    bad = fl.Telemetry(t=f.telemetry.t, v_ned=np.where(True, np.nan, f.telemetry.v_ned), rpy=f.telemetry.rpy)
    with pytest.raises(ValueError, match="NaN"):
        fl.write_telemetry(bad, tmp_path / "t.csv")
    assert not (tmp_path / "t.csv").exists()
    degrees = replace(f.telemetry, lla=f.telemetry.lla + [0.0, 170.0, 0.0])     # lon in degrees
    with pytest.raises(ValueError, match="lon of row 0 is beyond 6.28319; lat, lon must be radians"):
        fl.write_telemetry(degrees, tmp_path / "t.csv")
    assert not (tmp_path / "t.csv").exists()


# --------------------------------------------------------------------------- CLI
def test_cli_check_ok_and_one_line_error(tmp_path, capsys):
    write_foreign_flight(tmp_path, n_frames=5)
    assert main(["check", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "foreign-hover" in out and "detections" in out and "ok:" in out
    edit_cell(tmp_path / "groundtruth.csv", 3, "y", "NaN")
    assert main(["check", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"fgloc: error: {tmp_path / 'groundtruth.csv'}: line 3, column 'y': expected a finite number, got 'NaN'"


def test_cli_check_subprocess(tmp_path):
    (tmp_path / "camera.yaml").write_text("[")
    r = subprocess.run([sys.executable, "-m", "fgloc", "check", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1 and "camera.yaml" in r.stderr
