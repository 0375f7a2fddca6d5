"""The scan: cuts and raster from antenna.yaml, QGC WPL 110 missions through pymavlink in
WGS-84 and back, the coverage check, the mission flown by the simulator, and the whole loop
plan scan -> simulate --mission -> fgloc source against the simulator's truth."""
from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from fgloc.antenna.files import Antenna, read_source, write_antenna
from fgloc.antenna.mission import Mission, l_to_lla, lla_to_l, read_mission, write_mission
from fgloc.antenna.scan import cut_mission, raster_mission
from fgloc.cli import main
from fgloc.flight import read_landmarks, write_landmarks
from fgloc.geodesy import lla_to_enu
from fgloc.sim.mission import mission_path
from fgloc.survey import thesis_map

ORIGIN_DEG = np.array([-33.93, 18.86, 110.0])
ORIGIN = np.array([math.radians(ORIGIN_DEG[0]), math.radians(ORIGIN_DEG[1]), ORIGIN_DEG[2]])
ANT = Antenna(aut_origin=np.array([0.5, 3.5, 0.0]), aut_yaw=0.2, aut_origin_sigma=0.002,
              lever_arm=np.array([0.0, 0.0, -0.3]), lever_arm_sigma=0.002, axis=np.array([0.0, 1.0, 0.0]))


@pytest.fixture
def site(tmp_path):
    write_landmarks(replace(thesis_map(), origin_lla=ORIGIN_DEG, o_la=0.3), tmp_path / "landmarks.yaml")
    write_antenna(ANT, tmp_path / "antenna.yaml")
    return tmp_path


def test_l_to_lla_inverts_lla_to_enu():
    p = np.array([[0.0, 0.0, 0.0], [3.0, -4.0, 2.5], [120.0, 80.0, -3.0]])
    lla = l_to_lla(p, ORIGIN, 0.3)
    assert np.allclose(lla_to_l(lla, ORIGIN, 0.3), p, atol=1e-6)
    enu = lla_to_enu(lla, ORIGIN)                          # independent: east of L's x at O_LA = 0.3
    assert np.allclose(enu[1], [3 * math.cos(0.3) + 4 * math.sin(0.3), 3 * math.sin(0.3) - 4 * math.cos(0.3), 2.5],
                       atol=1e-6)


def test_cuts_and_raster_geometry():
    m = cut_mission(ANT, ("E", "H"), length=4.0, height=2.5, speed=0.5, hover=3.0)
    u, v = np.array([math.cos(0.2), math.sin(0.2), 0.0]), np.array([-math.sin(0.2), math.cos(0.2), 0.0])
    top = ANT.aut_origin + [0, 0, 2.5]
    assert np.allclose(m.points_L, [top - 2 * u, top + 2 * u, top + 2 * v, top - 2 * v])
    assert np.all(m.hold == 3.0) and np.all(m.speed == 0.5)
    r = raster_mission(ANT, 0.5, length=2.0, height=2.5)
    assert len(r.points_L) == 10 and np.allclose(r.points_L[:, 2], 2.5)
    d = (r.points_L - top) @ np.stack([u, v]).T
    assert np.allclose(np.unique(np.round(d[:, 1], 9)), [-1.0, -0.5, 0.0, 0.5, 1.0])
    assert np.allclose(np.abs(d[:, 0]), 1.0)


def test_mission_file_through_pymavlink_round_trip(tmp_path):
    from pymavlink import mavwp
    m = Mission(points_L=np.array([[0.0, 0.0, 2.0], [3.0, 1.0, 2.5], [3.0, 4.0, 2.5]]), hold=np.array([2.0, 0.0, 5.0]),
                speed=np.array([0.5, 0.5, 1.0]))
    p = write_mission(tmp_path / "m.waypoints", m, ORIGIN, 0.3)
    assert p.read_text().startswith("QGC WPL 110\n")
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(p)) == 6                        # home, 3 waypoints, 2 speed changes
    assert [loader.wp(i).command for i in range(6)] == [16, 16, 178, 16, 178, 16]
    back = read_mission(p, ORIGIN, 0.3)
    assert np.allclose(back.points_L, m.points_L, atol=0.15)          # the format's 1e-6 degrees
    assert np.array_equal(back.hold, m.hold) and np.array_equal(back.speed[1:], m.speed[1:])


def test_mission_path_holds_at_waypoints_and_keeps_the_speed():
    m = Mission(points_L=np.array([[0.0, 0.0, 2.0], [3.0, 0.0, 2.0], [3.0, 2.0, 2.5]]), hold=np.array([1.0, 2.0, 1.0]),
                speed=np.array([0.5, 0.5, 0.5]))
    path = mission_path(m, "hold")
    t = np.linspace(0, path.duration, 4001)
    st = path.state(t)
    speed = np.linalg.norm(st.v_L, axis=1)
    assert speed.max() <= 0.5 + 1e-9 and speed.max() > 0.49
    t1 = 3.0 + 1.875 * 3.0 / 0.5                           # start hover 2 s + hold 1 s, then the first leg
    i = np.searchsorted(t, t1 + 1.0)
    assert np.allclose(st.p_L[i], [3.0, 0.0, 2.0], atol=1e-9) and speed[i] < 1e-9
    assert np.allclose(st.p_L[-1], [3.0, 2.0, 2.5]) and np.allclose(st.R_L_B[-1][:, 0], [0, 1, 0], atol=1e-9)


def test_plan_scan_cli_and_its_errors(site, capsys):
    out = site / "cuts.waypoints"
    assert main(["plan", "scan", str(site / "antenna.yaml"), "--cuts", "E,H", "--length", "3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "4 waypoints" in text and re.search(r"\d+\.\d % of the path with >= 3 landmarks", text)
    assert (site / "cuts.png").stat().st_size > 1000
    assert main(["plan", "scan", str(site), "--raster", "0.5", "--length", "2", "--out", str(site / "r.waypoints")]) == 0
    capsys.readouterr()
    assert main(["plan", "scan", str(site), "--cuts", "E,Q", "--out", str(site / "x.waypoints")]) == 1
    assert "unknown cut 'Q'" in capsys.readouterr().err
    lm = read_landmarks(site / "landmarks.yaml")
    write_landmarks(replace(lm, origin_lla=None), site / "landmarks.yaml")
    assert main(["plan", "scan", str(site), "--out", str(site / "x.waypoints")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "landmarks.yaml: no origin_lla" in err[0] and not (site / "x.waypoints").exists()


def test_the_loop_plan_simulate_source(site, capsys):
    mission = site / "cuts.waypoints"
    assert main(["plan", "scan", str(site), "--length", "2", "--hover", "1", "--out", str(mission)]) == 0
    flight = site / "flight"
    assert main(["simulate", str(flight), "--mission", str(mission), "--landmarks", str(site / "landmarks.yaml"),
                 "--antenna", str(site / "antenna.yaml"), "--seed", "2", "--no-progress"]) == 0
    assert (flight / "flight.yaml").read_text().count("time_origin_unix") == 1
    assert (flight / "samples.csv").read_text().startswith("t_unix,sample\n")
    assert main(["source", str(flight), "--no-progress"]) == 0
    capsys.readouterr()
    src = read_source(flight / "out" / "source.csv")
    truth = np.genfromtxt(flight / "source_truth.csv", delimiter=",", names=True)
    assert np.allclose(src["t"], truth["t"], atol=1e-6)
    m = src["in_view"] == 1
    assert m.mean() > 0.5
    for c in ("x", "y", "z"):
        e = src[c][m] - truth[c][m]
        assert np.abs(e).mean() < 0.004 and np.mean(np.abs(e) < 3 * src["sigma_" + c][m]) > 0.97
    dpsi = (src["psi"][m] - truth["psi"][m] + np.pi / 2) % np.pi - np.pi / 2
    assert np.degrees(np.abs(dpsi).mean()) < 0.3
