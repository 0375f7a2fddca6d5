"""MAVLink .tlog import on small logs written in the test with pymavlink's encoder: every
message type, units, source priority, reboots, late packets, gaps, damage, bad input."""
from __future__ import annotations

import struct

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav2

from fgloc.cli import main
from fgloc.config import from_mapping, load_yaml
from fgloc.errors import ConfigError, TelemetryError
from fgloc.flight import Telemetry, read_telemetry
from fgloc.telemetry import TelemetryConfig, load_telemetry_config, read_log, write_tlog

EPOCH = 1.7e9


def tlog_bytes(events, sys_id=1, comp_id=1):
    """Pack ``(t_boot, message)`` or ``(t_boot, message, sys, comp)`` events as a tlog, in the
    order given, each with its 8-byte receive time (EPOCH + t)."""
    links = {}
    out = bytearray()
    for ev in events:
        t, msg = ev[0], ev[1]
        s, c = (ev[2], ev[3]) if len(ev) == 4 else (sys_id, comp_id)
        link = links.setdefault((s, c), mav2.MAVLink(None, srcSystem=s, srcComponent=c))
        out += struct.pack(">Q", int(round((EPOCH + t) * 1e6))) + msg.pack(link)
    return bytes(out)


def att(t, r, p, y):
    return mav2.MAVLink_attitude_message(int(round(t * 1e3)), r, p, y, 0, 0, 0)


def lpn(t, v):
    return mav2.MAVLink_local_position_ned_message(int(round(t * 1e3)), 0, 0, 0, *v)


def gpi(t, v_cms, lat=0, lon=0, alt=0, hdg=65535):
    return mav2.MAVLink_global_position_int_message(int(round(t * 1e3)), lat, lon, alt, 0, *v_cms, hdg)


def flight_events(t, with_lpn=True, with_gpi=True, with_att=True):
    ev = []
    for ti in t:
        if with_att:
            ev.append((ti, att(ti, 0.1, -0.05, 0.5 * np.sin(ti))))
        if with_lpn:
            ev.append((ti, lpn(ti, (1.0, 0.25 * ti, -0.5))))
        if with_gpi:
            ev.append((ti, gpi(ti, (150, -20, 7), 473977420, 85455940, 500000, 9000)))
    return ev


def assert_angles_close(a, b, atol):
    """Angles equal modulo 2 pi (float32 -pi comes back as +pi after wrapping)."""
    d = np.angle(np.exp(1j * (np.asarray(a, float) - np.asarray(b, float))))
    assert np.max(np.abs(d)) <= atol, np.max(np.abs(d))


def _telemetry(n=40, rate=5.0, heading=True, lla=True):
    t = 2.0 + np.arange(n) / rate
    yaw = np.mod(np.pi - 0.3 + 0.05 * np.arange(n) + np.pi, 2 * np.pi) - np.pi   # crosses +-pi
    rpy = np.stack([0.1 * np.sin(t), 0.05 * np.cos(t), yaw], -1)
    v = np.stack([np.cos(t), 0.5 * np.sin(t), 0.1 * t - 0.3], -1)
    h = np.mod(yaw + 0.01, 2 * np.pi) if heading else None
    pos = np.stack([np.deg2rad(47.397742 + 1e-6 * np.arange(n)), np.deg2rad(8.545594 + 2e-6 * np.arange(n)),
                    488.0 + 0.01 * np.arange(n)], -1) if lla else None          # radians (spec section 1)
    return Telemetry(t=t, v_ned=v, rpy=rpy, heading=h, lla=pos, source="sim")


# --------------------------------------------------------------------------- write_tlog
def test_write_tlog_as_pymavlink_reads_it(tmp_path):
    tel = _telemetry()
    cams = [2.5, 3.5, 4.5]
    path = write_tlog(tel, tmp_path / "a.tlog", unix_offset=1.6e9, camera_times=cams)
    conn = mavutil.mavlogfile(str(path))
    got = {}
    while (m := conn.recv_match()) is not None:
        got.setdefault(m.get_type(), []).append(m)
    a = got["ATTITUDE"]
    assert [m.time_boot_ms for m in a] == [int(round(x * 1e3)) for x in tel.t]
    np.testing.assert_allclose([[m.roll, m.pitch, m.yaw] for m in a], tel.rpy.astype(np.float32), rtol=0, atol=0)
    g = got["GLOBAL_POSITION_INT"]
    assert [m.vx for m in g] == [int(round(x * 100)) for x in tel.v_ned[:, 0]]          # cm/s
    assert [m.hdg for m in g] == [int(round(np.rad2deg(h) * 100)) for h in tel.heading]   # cdeg
    assert [m.lat for m in g] == [int(round(np.rad2deg(x) * 1e7)) for x in tel.lla[:, 0]]            # degE7
    assert [m.alt for m in g] == [int(round(x * 1e3)) for x in tel.lla[:, 2]]            # mm
    np.testing.assert_allclose([[m.vx, m.vy, m.vz] for m in got["LOCAL_POSITION_NED"]],
                               tel.v_ned.astype(np.float32), rtol=0, atol=0)
    st = got["SYSTEM_TIME"]
    assert all(abs(m.time_unix_usec * 1e-6 - m.time_boot_ms * 1e-3 - 1.6e9) < 1e-3 for m in st)
    cf = got["CAMERA_FEEDBACK"]
    np.testing.assert_allclose([m.time_usec * 1e-6 - 1.6e9 for m in cf], cams, atol=1e-6)
    assert a[0]._timestamp == pytest.approx(1.6e9 + tel.t[0], abs=1e-6)     # tlog receive time


def test_roundtrip_through_a_tlog(tmp_path):
    tel = _telemetry()
    res = read_log(write_tlog(tel, tmp_path / "telemetry.tlog"))
    out = res.telemetry
    assert out.source == "telemetry.tlog"
    assert res.report.used["attitude"] == "ATTITUDE"
    assert res.report.used["velocity"] == "LOCAL_POSITION_NED"       # float, preferred over cm/s
    np.testing.assert_allclose(out.t, tel.t, atol=5e-4)                # whole milliseconds
    np.testing.assert_allclose(out.v_ned, tel.v_ned, atol=1e-6)        # float32
    assert_angles_close(out.rpy, tel.rpy, 1e-6)
    assert_angles_close(out.heading, tel.heading, np.deg2rad(0.005) + 1e-9)    # cdeg
    np.testing.assert_allclose(out.lla[:, :2], tel.lla[:, :2], atol=np.deg2rad(1e-7))
    np.testing.assert_allclose(out.lla[:, 2], tel.lla[:, 2], atol=1e-3)
    assert np.all(np.diff(out.t) > 0)
    assert res.report.rows == len(tel.t) and res.report.gaps == []


def test_attitude_quaternion_and_no_heading_or_position(tmp_path):
    tel = _telemetry(heading=False, lla=False)
    res = read_log(write_tlog(tel, tmp_path / "q.tlog", attitude="ATTITUDE_QUATERNION",
                              velocity=("GLOBAL_POSITION_INT",)))
    assert res.report.used["attitude"] == "ATTITUDE_QUATERNION"
    assert res.report.used["velocity"] == "GLOBAL_POSITION_INT"
    assert_angles_close(res.telemetry.rpy, tel.rpy, 1e-6)
    np.testing.assert_allclose(res.telemetry.v_ned, tel.v_ned, atol=0.005 + 1e-9)    # cm/s rounding
    assert res.telemetry.heading is None and res.telemetry.lla is None          # hdg 65535, lat=lon=0


def test_quaternion_by_hand(tmp_path):
    # w, x, y, z of a 90 deg yaw: (cos 45, 0, 0, sin 45) -> yaw +pi/2 (east)
    c = np.cos(np.pi / 4)
    ev = []
    for t in (1.0, 1.2, 1.4):
        ev.append((t, mav2.MAVLink_attitude_quaternion_message(int(t * 1e3), c, 0, 0, c, 0, 0, 0, [0, 0, 0, 0])))
        ev.append((t, lpn(t, (0, 0, 0))))
    (tmp_path / "q.tlog").write_bytes(tlog_bytes(ev))
    rpy = read_log(tmp_path / "q.tlog").telemetry.rpy
    np.testing.assert_allclose(rpy, [[0, 0, np.pi / 2]] * 3, atol=1e-7)


# --------------------------------------------------------------------------- priority
def test_source_priority_and_override(tmp_path):
    t = 1.0 + np.arange(20) * 0.2
    (tmp_path / "p.tlog").write_bytes(tlog_bytes(flight_events(t)))
    res = read_log(tmp_path / "p.tlog")
    assert res.report.used["velocity"] == "LOCAL_POSITION_NED"
    np.testing.assert_allclose(res.telemetry.v_ned[:, 1], 0.25 * t, atol=1e-6)
    assert res.report.available["velocity"] == {"LOCAL_POSITION_NED": 20, "GLOBAL_POSITION_INT": 20}
    cfg = TelemetryConfig(velocity=("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"))
    res2 = read_log(tmp_path / "p.tlog", cfg)
    assert res2.report.used["velocity"] == "GLOBAL_POSITION_INT"
    np.testing.assert_allclose(res2.telemetry.v_ned, [[1.50, -0.20, 0.07]] * 20, atol=1e-12)   # cm/s -> m/s
    np.testing.assert_allclose(res2.telemetry.lla[0], [np.deg2rad(47.397742), np.deg2rad(8.545594), 500.0], atol=1e-9)
    np.testing.assert_allclose(res2.telemetry.heading, np.deg2rad(90.0), atol=1e-12)
    # a config file overrides the same way
    (tmp_path / "c.yaml").write_text("telemetry:\n  velocity: [GLOBAL_POSITION_INT]\n")
    assert read_log(tmp_path / "p.tlog", tmp_path / "c.yaml").report.used["velocity"] == "GLOBAL_POSITION_INT"


def test_vehicle_is_the_system_sending_most_attitude(tmp_path):
    t = 1.0 + np.arange(20) * 0.2
    ev = flight_events(t, with_gpi=False)
    other = [(ti, att(ti, 1.0, 1.0, 1.0), 2, 1) for ti in t[:5]] + [(ti, lpn(ti, (9, 9, 9)), 2, 1) for ti in t[:5]]
    (tmp_path / "s.tlog").write_bytes(tlog_bytes(sorted(ev + other, key=lambda e: e[0])))
    res = read_log(tmp_path / "s.tlog")
    assert res.report.system == (1, 1)
    np.testing.assert_allclose(res.telemetry.rpy[:, 0], 0.1, atol=1e-7)
    res2 = read_log(tmp_path / "s.tlog", TelemetryConfig(system_id=2))
    assert res2.report.system == (2, 1) and res2.report.rows == 5
    np.testing.assert_allclose(res2.telemetry.v_ned, 9.0)


# --------------------------------------------------------------------------- clock
def test_unix_offset_and_camera_feedback(tmp_path):
    tel = _telemetry()
    cams = np.array([2.5, 3.0, 5.25])
    res = read_log(write_tlog(tel, tmp_path / "c.tlog", unix_offset=1.6e9 + 0.123, camera_times=cams))
    r = res.report
    assert r.unix_offset_source == "SYSTEM_TIME"
    assert r.unix_offset == pytest.approx(1.6e9 + 0.123, abs=1e-3)
    assert r.camera.source == "CAMERA_FEEDBACK"
    np.testing.assert_allclose(r.camera.t, cams, atol=1e-3)
    np.testing.assert_allclose(r.camera.t_unix, cams + 1.6e9 + 0.123, atol=1e-6)
    assert r.camera.index.tolist() == [0, 1, 2]
    assert "3 triggers from CAMERA_FEEDBACK" in r.format()
    # without SYSTEM_TIME the feedback is stamped with boot time and there is no Unix time
    r2 = read_log(write_tlog(tel, tmp_path / "d.tlog", camera_times=cams)).report
    assert r2.unix_offset is None and r2.camera.t_unix is None
    np.testing.assert_allclose(r2.camera.t, cams, atol=1e-6)


# --------------------------------------------------------------------------- bad input
def test_reboot_keeps_the_longest_boot(tmp_path):
    boot1 = 100.0 + np.arange(10) * 0.2                       # 10 samples
    boot2 = 3.0 + np.arange(30) * 0.2                         # clock restarted: 30 samples
    (tmp_path / "r.tlog").write_bytes(tlog_bytes(flight_events(boot1) + flight_events(boot2)))
    res = read_log(tmp_path / "r.tlog")
    r = res.report
    assert len(r.boots) == 2 and r.boot_used == 1
    assert r.boots[0][2] == 10 and r.boots[1][2] == 30
    np.testing.assert_allclose(res.telemetry.t, boot2, atol=5e-4)
    assert r.other_boots_dropped["ATTITUDE"] == 10 and r.other_boots_dropped["LOCAL_POSITION_NED"] == 10
    assert "reboots   1" in r.format()


def test_late_packets_are_dropped_and_counted(tmp_path):
    t = 1.0 + np.arange(30) * 0.25
    ev = flight_events(t, with_gpi=False)
    late = [(5.0, att(2.0, 0.9, 0.9, 0.9)), (5.0, lpn(2.0, (7, 7, 7))), (5.0, att(2.25, 0.9, 0.9, 0.9))]
    k = next(i for i, e in enumerate(ev) if e[0] > 5.0)
    (tmp_path / "l.tlog").write_bytes(tlog_bytes(ev[:k] + late + ev[k:]))
    res = read_log(tmp_path / "l.tlog")
    assert res.report.late == {"ATTITUDE": 2, "LOCAL_POSITION_NED": 1}
    assert res.report.boots == [(1.0, t[-1], 30)]
    np.testing.assert_allclose(res.telemetry.t, t, atol=5e-4)
    np.testing.assert_allclose(res.telemetry.rpy[:, 0], 0.1, atol=1e-7)     # no late value got in
    assert "2 ATTITUDE late (out-of-order)" in res.report.format()


def test_velocity_gap_is_not_bridged(tmp_path):
    t = 1.0 + np.arange(40) * 0.2                            # 1.0 .. 8.8 s
    ev = [(ti, att(ti, 0, 0, 0)) for ti in t] + [(ti, lpn(ti, (1, 0, 0))) for ti in t if not 3.0 < ti < 6.0]
    (tmp_path / "g.tlog").write_bytes(tlog_bytes(sorted(ev, key=lambda e: e[0])))
    res = read_log(tmp_path / "g.tlog")
    r = res.report
    assert r.rows_dropped_velocity_gap == 14                  # attitude rows at 3.2 .. 5.8 s
    assert len(r.gaps) == 1 and r.gaps[0] == pytest.approx((3.0, 6.0), abs=1e-3)
    from fgloc.align import flag_gaps
    assert flag_gaps(res.telemetry, [2.0, 4.5, 7.0], r.max_gap).tolist() == [False, True, False]
    # a looser limit bridges it
    assert read_log(tmp_path / "g.tlog", TelemetryConfig(max_gap=5.0)).report.rows == 40


def test_implausible_values_are_dropped_and_counted(tmp_path):
    t = 1.0 + np.arange(10) * 0.2
    ev = flight_events(t, with_gpi=False)
    ev.insert(6, (t[2] + 0.1, att(t[2] + 0.1, float("nan"), 0, 0)))
    ev.insert(6, (t[2] + 0.1, lpn(t[2] + 0.1, (500.0, 0, 0))))            # 500 m/s
    (tmp_path / "b.tlog").write_bytes(tlog_bytes(ev))
    r = read_log(tmp_path / "b.tlog").report
    assert r.bad_values == {"ATTITUDE": 1, "LOCAL_POSITION_NED": 1}
    assert r.rows == 10


@pytest.mark.parametrize("missing", ["attitude", "velocity"])
def test_missing_quantity_is_a_clear_error(tmp_path, missing):
    t = 1.0 + np.arange(10) * 0.2
    ev = flight_events(t, with_att=missing != "attitude", with_lpn=missing != "velocity",
                       with_gpi=missing != "velocity")
    (tmp_path / "m.tlog").write_bytes(tlog_bytes(ev))
    with pytest.raises(TelemetryError, match=rf"m\.tlog: no {missing} in this log"):
        read_log(tmp_path / "m.tlog")


def test_damaged_and_truncated_tlog(tmp_path):
    tel = _telemetry(n=200)
    good = write_tlog(tel, tmp_path / "good.tlog").read_bytes()
    bad = bytearray(good)
    mid = len(bad) // 2
    bad[mid:mid + 300] = np.random.default_rng(1).integers(0, 256, 300, dtype=np.uint8).tobytes()
    (tmp_path / "bad.tlog").write_bytes(bytes(bad[:-17]))
    res = read_log(tmp_path / "bad.tlog")
    r = res.report
    assert r.bad_data >= 1 and r.bad_bytes > 0
    assert r.truncated
    assert 150 < r.rows < 200
    # every row that survived is exactly a row of the original
    k = np.searchsorted(np.round(tel.t, 3), np.round(res.telemetry.t, 3))
    np.testing.assert_allclose(res.telemetry.v_ned, tel.v_ned[k], atol=1e-6)
    assert_angles_close(res.telemetry.rpy, tel.rpy[k], 1e-6)
    assert "damage" in r.format() and "truncated" in r.format()


@pytest.mark.parametrize("content", [b"", b"t,vn,ve,vd,roll,pitch,yaw\n1,2,3,4,5,6,7\n", bytes(range(256)) * 20])
def test_not_a_log(tmp_path, content, capsys):
    p = tmp_path / "x.tlog"
    p.write_bytes(content)
    with pytest.raises(TelemetryError, match=r"x\.tlog: "):
        read_log(p)
    assert main(["import-telemetry", str(p), "--out", str(tmp_path / "o.csv")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fgloc: error:") and "x.tlog" in err[0]
    assert not (tmp_path / "o.csv").exists()


def test_missing_file():
    with pytest.raises(TelemetryError, match="file not found"):
        read_log("/nonexistent/telemetry.tlog")


# --------------------------------------------------------------------------- CLI + config
def test_cli_writes_the_spec_csv(tmp_path, capsys):
    tel = _telemetry()
    log = write_tlog(tel, tmp_path / "flight.tlog", unix_offset=1.6e9)
    assert main(["import-telemetry", str(log)]) == 0
    cap = capsys.readouterr()
    assert "attitude  ATTITUDE (40 samples)" in cap.out and "wrote" in cap.err     # result / status line
    back = read_telemetry(tmp_path / "telemetry.csv")
    res = read_log(log)
    np.testing.assert_array_equal(back.t, res.telemetry.t)
    np.testing.assert_array_equal(back.v_ned, res.telemetry.v_ned)
    np.testing.assert_array_equal(back.rpy, res.telemetry.rpy)
    np.testing.assert_array_equal(back.lla, res.telemetry.lla)
    # --out and --plot
    png = tmp_path / "fig" / "telemetry.png"
    assert main(["import-telemetry", str(log), "--out", str(tmp_path / "x.csv"), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
    assert (tmp_path / "x.csv").is_file()


def test_shipped_config_equals_the_defaults():
    from fgloc.config import config_path
    data = load_yaml(config_path("telemetry"))["telemetry"]
    assert from_mapping(TelemetryConfig, data) == TelemetryConfig()
    assert set(data) == set(TelemetryConfig.__dataclass_fields__)
    assert load_telemetry_config() == TelemetryConfig()


def test_config_rejects_unknown_keys_and_messages(tmp_path):
    (tmp_path / "a.yaml").write_text("telemetry:\n  max_gapp: 2\n")
    with pytest.raises(ConfigError, match="max_gapp"):
        load_telemetry_config(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("telemetry:\n  velocity: [GPS_RAW_INT]\n")
    with pytest.raises(ConfigError, match="GPS_RAW_INT"):
        load_telemetry_config(tmp_path / "b.yaml")
