"""antenna.yaml, samples.csv and source.csv (spec section 6) and the v3 keys of camera.yaml
and landmarks.yaml: round trips, and every kind of bad input one line naming file and key or
line, nothing written."""
from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

from fgloc import flight as fl
from fgloc.antenna.files import (SOURCE_COLUMNS, read_antenna, read_samples, read_source, write_antenna,
                                 write_samples, write_source)
from fgloc.errors import FlightFormatError
from tests.test_flight_roundtrip import make_flight

GOOD = """aut:
  origin: [1.0, 2.0, 0.3]
  origin_sigma: 0.002
  yaw: 0.25
source:
  lever_arm: [0.0, 0.0, -0.30]
  lever_arm_sigma: 0.002
  axis: [0.0, 1.0, 0.0]
"""


def raises(fn, *args, match, **kw):
    with pytest.raises(FlightFormatError) as info:
        fn(*args, **kw)
    msg = str(info.value)
    assert re.search(match, msg), msg
    assert "\n" not in msg
    return msg


def test_antenna_yaml_reads_the_spec_example_and_round_trips(tmp_path):
    p = tmp_path / "antenna.yaml"
    p.write_text(GOOD)
    a = read_antenna(p)
    assert np.allclose(a.aut_origin, [1.0, 2.0, 0.3]) and a.aut_yaw == 0.25 and a.aut_origin_sigma == 0.002
    assert np.allclose(a.lever_arm, [0, 0, -0.3]) and a.lever_arm_sigma == 0.002 and np.allclose(a.axis, [0, 1, 0])
    q = tmp_path / "copy.yaml"
    write_antenna(a, q)
    b = read_antenna(q)
    for f in ("aut_origin", "lever_arm", "axis"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
    assert (a.aut_yaw, a.aut_origin_sigma, a.lever_arm_sigma) == (b.aut_yaw, b.aut_origin_sigma, b.lever_arm_sigma)


def test_antenna_yaml_optional_keys_default(tmp_path):
    p = tmp_path / "antenna.yaml"
    p.write_text("aut: {origin: [0, 0, 0]}\nsource: {lever_arm: [0, 0, -0.2], axis: [1, 0, 0]}\n")
    a = read_antenna(p)
    assert a.aut_yaw == 0.0 and a.aut_origin_sigma == 0.0 and a.lever_arm_sigma == 0.0


@pytest.mark.parametrize("old,new,key,match", [
    ("  yaw: 0.25", "  yaw: 0.25\n  colour: red", "aut.colour", "unknown key"),
    ("source:", "extra: 1\nsource:", "extra", "unknown key"),
    ("axis: [0.0, 1.0, 0.0]", "axis: [0.0, 1.1, 0.0]", "source.axis", r"unit vector.*1\.1"),
    ("axis: [0.0, 1.0, 0.0]", "axis: [0.0, .nan, 0.0]", "source.axis[1]", "finite"),
    ("origin: [1.0, 2.0, 0.3]", "origin: [1.0, 2.0]", "aut.origin", "list of 3"),
    ("lever_arm_sigma: 0.002", "lever_arm_sigma: -1", "source.lever_arm_sigma", ">= 0"),
    ("  yaw: 0.25", "  yaw: 45", "aut.yaw", "radians"),
    ("  lever_arm: [0.0, 0.0, -0.30]\n", "", "source", "missing key 'lever_arm'"),
])
def test_antenna_yaml_errors_name_file_and_key(tmp_path, old, new, key, match):
    p = tmp_path / "antenna.yaml"
    assert old in GOOD
    p.write_text(GOOD.replace(old, new))
    msg = raises(read_antenna, p, match=match)
    assert "antenna.yaml" in msg and f"key '{key}'" in msg, msg


def test_samples_camera_clock_and_passthrough(tmp_path):
    p = tmp_path / "samples.csv"
    p.write_text("t,power_dbm,channel\n1.0,-40.5,A\n1.02,-40.25,B\n1.04,nan,A\n")
    s = read_samples(p)
    assert np.allclose(s.t, [1.0, 1.02, 1.04])
    assert s.columns == {"power_dbm": ["-40.5", "-40.25", "nan"], "channel": ["A", "B", "A"]}
    assert s.lines == [2, 3, 4]


def test_samples_utc_need_the_time_origin(tmp_path):
    p = tmp_path / "samples.csv"
    p.write_text("t_unix,power\n1700000010.5,1\n1700000010.52,2\n")
    s = read_samples(p, time_origin_unix=1700000000.0)
    assert np.allclose(s.t, [10.5, 10.52], atol=1e-6)
    assert s.columns["t_unix"] == ["1700000010.5", "1700000010.52"]     # kept among the passed-through
    raises(read_samples, p, match=r"samples.csv.*t_unix.*time_origin_unix")


@pytest.mark.parametrize("text,match", [
    ("t\n1.0\n1.0\n", r"line 3.*strictly increasing"),
    ("t\n1.0\n0.5\n", r"line 3.*strictly increasing"),
    ("t\n1.0\nnan\n", r"line 3, column 't'.*finite"),
    ("t,p\n1.0,1\n2.0\n", r"line 3.*cells"),
    ("power\n1\n", r"one of the columns t, t_unix"),
    ("t,t_unix\n1,2\n", r"both 't' and 't_unix'"),
    ("t\n", r"at least 1 samples"),
])
def test_samples_errors_name_file_and_line(tmp_path, text, match):
    p = tmp_path / "samples.csv"
    p.write_text(text)
    msg = raises(read_samples, p, match=match, time_origin_unix=0.0)
    assert "samples.csv" in msg


def test_source_csv_round_trip_passthrough_inf_and_refusals(tmp_path):
    n = 3
    vals = {c: np.arange(n) + 0.5 for c in SOURCE_COLUMNS[1:-1]}
    vals["sigma_phi"] = np.array([0.1, np.inf, 0.2])
    p = tmp_path / "source.csv"
    write_source(p, np.array([1.0, 2.0, 3.0]), vals, [1, 0, 1], {"power": ["-1", "-2", "-3"]})
    text = p.read_text().splitlines()
    assert text[0] == ",".join(SOURCE_COLUMNS) + ",power"
    assert text[2].endswith(",inf,1.5,0,-2")
    back = read_source(p)
    assert np.isinf(back["sigma_phi"][1]) and np.array_equal(back["in_view"], [1, 0, 1])
    with pytest.raises(ValueError, match="name of a source.csv column"):
        write_source(tmp_path / "other.csv", np.ones(3), vals, [1, 1, 1], {"theta": ["1", "2", "3"]})
    bad = dict(vals, x=np.array([0.0, np.nan, 1.0]))
    with pytest.raises(ValueError):
        write_source(p, np.ones(3), bad, [1, 1, 1])
    assert p.read_text().splitlines()[0].endswith(",power")           # the earlier file is intact
    assert not (tmp_path / "other.csv").exists()


def test_samples_writer_round_trip(tmp_path):
    p = tmp_path / "samples.csv"
    write_samples([1700000000.25, 1700000000.27], p, {"power": [1.5, 2.5]}, unix=True)
    s = read_samples(p, time_origin_unix=1700000000.0)
    assert np.allclose(s.t, [0.25, 0.27], atol=1e-6) and s.columns["power"] == ["1.5", "2.5"]


def test_v3_keys_of_camera_and_landmarks_round_trip_and_are_checked(tmp_path):
    f = make_flight(tmp_path)
    f = replace(f, camera=replace(f.camera, mounting_sigma=0.01),
                landmarks=replace(f.landmarks, origin_lla=np.array([-33.93, 18.86, 110.0]), o_la=0.35))
    fl.write_flight(f, tmp_path)
    g = fl.read_flight(tmp_path)
    assert g.camera.mounting_sigma == 0.01 and g.landmarks.o_la == 0.35
    assert np.array_equal(g.landmarks.origin_lla, [-33.93, 18.86, 110.0])
    cam = tmp_path / "camera.yaml"
    cam.write_text(cam.read_text().replace("mounting_sigma: 0.01", "mounting_sigma: 5"))
    raises(fl.read_camera, cam, match=r"camera.yaml.*mounting_sigma.*radians")
    lm = tmp_path / "landmarks.yaml"
    lm.write_text(lm.read_text().replace("[-33.93, 18.86, 110.0]", "[-0.59, 18.86]"))
    raises(fl.read_landmarks, lm, match=r"landmarks.yaml.*origin_lla.*list of 3")
    lm.write_text(lm.read_text().replace("[-0.59, 18.86]", "[-133.0, 18.86, 110.0]"))
    raises(fl.read_landmarks, lm, match=r"origin_lla\[0\]'.*degrees")


def test_fgloc_check_reads_the_antenna_files(tmp_path, capsys):
    from fgloc.cli import main
    fl.write_flight(make_flight(tmp_path), tmp_path)
    (tmp_path / "antenna.yaml").write_text(GOOD)
    (tmp_path / "samples.csv").write_text("t,power\n0.1,1\n0.2,2\n")
    assert main(["check", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "antenna      AUT at (1.000, 2.000, 0.300)" in out and "samples      2 over [0.100, 0.200] s" in out
    (tmp_path / "antenna.yaml").write_text(GOOD.replace("axis: [0.0, 1.0, 0.0]", "axis: [0.0, 2.0, 0.0]"))
    assert main(["check", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "antenna.yaml" in err[0] and "source.axis" in err[0]
