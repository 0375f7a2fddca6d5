"""Spec v2 keys (lens model, rolling shutter, exposure, body rates, time origin, repeated ids):
read and written exactly, and bad values refused with one line naming the file and key."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fgloc import flight as fl
from fgloc.errors import FlightFormatError
from tests.test_flight_roundtrip import make_flight


def test_v2_keys_round_trip(tmp_path):
    f = make_flight(tmp_path)
    n = len(f.telemetry.t)
    rates = np.column_stack([np.linspace(-0.1, 0.1, n), np.full(n, 0.02), np.sin(np.arange(n))])
    f = replace(f, camera=replace(f.camera, readout_time=0.0333, exposure_time=0.004),
                telemetry=replace(f.telemetry, rates_frd=rates),
                meta=replace(f.meta, time_offset=-0.12, time_origin_unix=1_700_000_000.25))
    fl.write_flight(f, tmp_path)
    g = fl.read_flight(tmp_path)
    assert g.camera.readout_time == 0.0333 and g.camera.exposure_time == 0.004
    assert g.camera.distortion_model == "plumb_bob"
    np.testing.assert_array_equal(g.telemetry.rates_frd, rates)
    assert g.meta.time_offset == -0.12 and g.meta.time_origin_unix == 1_700_000_000.25


def test_equidistant_camera_round_trip(tmp_path):
    f = make_flight(tmp_path)
    cam = replace(f.camera, distortion_model="equidistant", dist=np.array([0.01, -0.002, 0.0003, -1e-5]))
    fl.write_camera(cam, tmp_path / "camera.yaml")
    got = fl.read_camera(tmp_path / "camera.yaml")
    assert got.distortion_model == "equidistant"
    np.testing.assert_array_equal(got.dist, cam.dist)


def test_v1_camera_reads_as_global_shutter_plumb_bob(tmp_path):
    fl.write_flight(make_flight(tmp_path), tmp_path)
    cam = fl.read_camera(tmp_path / "camera.yaml")
    assert cam.readout_time == 0.0 and cam.exposure_time is None and cam.distortion_model == "plumb_bob"
    assert "readout_time" not in (tmp_path / "camera.yaml").read_text()


@pytest.mark.parametrize("line,key,expect", [
    ("readout_time: -0.01", "readout_time", "expected seconds >= 0"),
    ("readout_time: .nan", "readout_time", "finite"),
    ("exposure_time: -1", "exposure_time", "expected seconds >= 0"),
    ("distortion_model: fisheye", "distortion_model", "expected one of plumb_bob, equidistant"),
])
def test_bad_v2_camera_values_name_file_and_key(tmp_path, line, key, expect):
    fl.write_flight(make_flight(tmp_path), tmp_path)
    p = tmp_path / "camera.yaml"
    p.write_text(p.read_text() + line + "\n")
    with pytest.raises(FlightFormatError) as info:
        fl.read_camera(p)
    msg = str(info.value)
    assert "camera.yaml" in msg and key in msg and expect in msg, msg
    assert "\n" not in msg


def test_equidistant_needs_four_coefficients(tmp_path):
    fl.write_flight(make_flight(tmp_path), tmp_path)
    p = tmp_path / "camera.yaml"
    p.write_text(p.read_text() + "distortion_model: equidistant\n")     # dist has 5 values
    with pytest.raises(FlightFormatError, match=r"camera.yaml.*dist"):
        fl.read_camera(p)


def test_rates_come_as_a_complete_group(tmp_path):
    fl.write_flight(make_flight(tmp_path), tmp_path)
    p = tmp_path / "telemetry.csv"
    lines = p.read_text().splitlines()
    lines = [lines[0] + ",p,q"] + [ln + ",0.0,0.0" for ln in lines[1:]]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(FlightFormatError, match=r"telemetry.csv.*r"):
        fl.read_telemetry(p)


def test_bad_time_origin_names_key(tmp_path):
    fl.write_flight(make_flight(tmp_path), tmp_path)
    (tmp_path / "flight.yaml").write_text("time_origin_unix: soon\n")
    with pytest.raises(FlightFormatError, match=r"flight.yaml.*time_origin_unix"):
        fl.read_flight_meta(tmp_path / "flight.yaml")


def test_readout_longer_than_frame_interval_is_refused(tmp_path):
    f = make_flight(tmp_path)
    interval = float(np.min(np.diff(f.frames.t)))
    fl.write_flight(replace(f, camera=replace(f.camera, readout_time=1.5 * interval)), tmp_path)
    with pytest.raises(FlightFormatError, match=r"camera.yaml, key 'readout_time': .*longer than the shortest frame"):
        fl.read_flight(tmp_path)
