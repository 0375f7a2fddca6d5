"""DataFlash .bin import on small logs written byte by byte in the test (tests/telemetry_dataflash.py):
degrees, EKF cores, GPS velocity, Unix time, camera triggers, reboots, units, damage."""
from __future__ import annotations

import numpy as np
import pytest

from fgloc.errors import TelemetryError
from fgloc.telemetry import TelemetryConfig, read_log
from tests.telemetry_dataflash import DataFlashWriter, standard_writer


def cycles(w, n, *, t0=1.0, dt=0.1, pi_switch=None, cores=(0, 1), att=(10.0, -5.0, 350.0), gps_every=0,
           cam_every=0):
    """n logging cycles like ArduPilot's: ATT, XKF1 per core, XKF4 per core (PI), GPS, CAM."""
    for i in range(n):
        us = int(round((t0 + dt * i) * 1e6))
        w.write("ATT", us, *att)
        for c in cores:
            w.write("XKF1", us + 100, c, 1.0 + c, 2.0 + c, 3.0 + c)      # core c: (1+c, 2+c, 3+c) m/s
        pi = 0 if pi_switch is None or i < pi_switch else 1
        for c in cores:
            w.write("XKF4", us + 100, c, pi)
        if gps_every and i % gps_every == 0:
            w.write("GPS", us + 200, 0, 3, 345600000 + 100 * i, 2300, 5.0, 90.0, 0.5, -35.0, 149.0, 500.0)
        if cam_every and i % cam_every == 0:
            w.write("CAM", us + 300, i // cam_every)
    return w


def test_att_degrees_to_radians_and_yaw_wrap(tmp_path):
    p = cycles(standard_writer(), 20).save(tmp_path / "a.bin")
    tel = read_log(p).telemetry
    np.testing.assert_allclose(tel.rpy, [np.deg2rad([10.0, -5.0, -10.0])] * len(tel.t), atol=1e-7)  # 350 -> -10
    assert tel.source == "a.bin" and tel.heading is None


def test_primary_core_follows_xkf4_pi(tmp_path):
    p = cycles(standard_writer(), 40, pi_switch=20).save(tmp_path / "c.bin")
    res = read_log(p)
    v = res.telemetry.v_ned
    t = res.telemetry.t
    # rows are at ATT times (0.1 ms before that cycle's XKF1); XKF4 follows XKF1 in a cycle, so
    # the switch reported in cycle 20 applies from cycle 21's XKF1 on
    t_switch = 1.0 + 2.1 + 100e-6
    np.testing.assert_allclose(v[t > t_switch + 1e-9], [[2.0, 3.0, 4.0]] * int(np.sum(t > t_switch + 1e-9)), atol=1e-12)
    np.testing.assert_allclose(v[t < t_switch - 0.1], [[1.0, 2.0, 3.0]] * int(np.sum(t < t_switch - 0.1)), atol=1e-12)
    assert res.report.ekf_cores == {0: 21, 1: 19}
    # a fixed core from the config
    res1 = read_log(p, TelemetryConfig(ekf_core=1))
    np.testing.assert_allclose(res1.telemetry.v_ned, [[2.0, 3.0, 4.0]] * res1.report.rows, atol=1e-12)


def test_old_format_nkf1_nkf6_cores(tmp_path):
    # ArduPilot 3.x: no core field; NKF1 is core 0, NKF6 core 1; NKF4.PI picks the primary
    w = DataFlashWriter()
    w.define("ATT", "Qfff", "TimeUS,Roll,Pitch,Yaw")
    w.define("NKF1", "Qfff", "TimeUS,VN,VE,VD")
    w.define("NKF6", "Qfff", "TimeUS,VN,VE,VD")
    w.define("NKF4", "Qb", "TimeUS,PI")
    for i in range(10):
        us = 1_000_000 + 100_000 * i
        w.write("ATT", us, 0.0, 0.0, 0.0)
        w.write("NKF1", us, 1.0, 0.0, 0.0)
        w.write("NKF6", us, -1.0, 0.0, 0.0)
        w.write("NKF4", us, 1)
    res = read_log(w.save(tmp_path / "old.bin"))
    assert res.report.used["velocity"] == "NKF1"
    np.testing.assert_allclose(res.telemetry.v_ned[:, 0], -1.0)
    assert res.report.ekf_cores == {1: 10}


def test_gps_velocity_status_and_unix_time(tmp_path):
    w = standard_writer()
    for i in range(30):
        us = 1_000_000 + 100_000 * i
        w.write("ATT", us, 0.0, 0.0, 0.0)
        if i % 2 == 0:
            status = 1 if i < 6 else 3                                  # no fix for the first samples
            w.write("GPS", us + 50, 0, status, 345600000 + 100 * i, 2300, 5.0, 90.0, 0.5, -35.0, 149.0, 500.0)
            w.write("GPS", us + 60, 1, 3, 345600000, 2300, 50.0, 0.0, 0.0, 0.0, 0.0, 0.0)   # 2nd receiver
    res = read_log(w.save(tmp_path / "g.bin"))
    r = res.report
    assert r.used["velocity"] == "GPS" and r.used["position"] == "GPS"
    # 5 m/s on course 90 deg (east), 0.5 m/s down
    np.testing.assert_allclose(res.telemetry.v_ned, [[0.0, 5.0, 0.5]] * r.rows, atol=1e-6)
    # the first fixed GPS sample is at 1.60005 s, so the first row is the ATT at 1.7 s
    assert res.telemetry.t[0] == pytest.approx(1.7, abs=1e-9)
    assert r.available["velocity"]["GPS"] == 12
    np.testing.assert_allclose(res.telemetry.lla, [[np.deg2rad(-35.0), np.deg2rad(149.0), 500.0]] * r.rows, atol=1e-6)
    # GPS week 2300, 345600.600 s of week at boot 1.60005 s; minus 18 leap seconds
    unix = 315964800 + 2300 * 604800 + 345600.6 - 18
    assert r.unix_offset == pytest.approx(unix - 1.60005, abs=1e-6)
    assert r.unix_offset_source.startswith("GPS")


def test_camera_triggers_cam_and_trig(tmp_path):
    w = cycles(standard_writer(), 30, cam_every=5)
    for k in range(3):
        w.write("TRIG", 1_050_000 + 1_000_000 * k, 100 + k)
    p = w.save(tmp_path / "cam.bin")
    r = read_log(p).report
    assert r.camera.source == "CAM"
    np.testing.assert_allclose(r.camera.t, 1.0 + 0.5 * np.arange(6) + 300e-6, atol=1e-9)
    assert r.camera.index.tolist() == list(range(6))
    r2 = read_log(p, TelemetryConfig(camera=("TRIG", "CAM"))).report
    assert r2.camera.source == "TRIG" and r2.camera.index.tolist() == [100, 101, 102]
    assert r2.available["camera"] == {"TRIG": 3, "CAM": 6}


def test_reboot_in_a_dataflash_log(tmp_path):
    w = standard_writer()
    cycles(w, 40, t0=50.0)
    cycles(w, 30, t0=2.0)                                              # clock restarted, ran 2.9 s
    r = read_log(w.save(tmp_path / "r.bin")).report
    assert len(r.boots) == 2 and r.boot_used == 0 and r.t_start > 49.0
    assert r.other_boots_dropped["ATT"] == 30 and r.other_boots_dropped["XKF1"] == 30
    # a restart that logged less than reboot_min_span (2 s) looks like late packets: dropped
    w2 = standard_writer()
    cycles(w2, 40, t0=50.0)
    cycles(w2, 15, t0=2.0)
    r2 = read_log(w2.save(tmp_path / "r2.bin")).report
    assert len(r2.boots) == 1 and r2.late["ATT"] == 15


def test_declared_units_are_checked(tmp_path):
    def log(unit_char):
        w = standard_writer(with_units=True)
        w.write("UNIT", 0, ord("s"), "s")
        w.write("UNIT", 0, ord("d"), "deg")
        w.write("UNIT", 0, ord("r"), "rad")
        w.write("FMTU", 0, w.types["ATT"][0], "s" + unit_char * 3, "----")
        return cycles(w, 10).save(tmp_path / f"u{unit_char}.bin")
    np.testing.assert_allclose(read_log(log("d")).telemetry.rpy[0], np.deg2rad([10, -5, -10]), atol=1e-7)
    with pytest.raises(TelemetryError, match=r"ATT\.Roll is logged in 'rad', expected deg"):
        read_log(log("r"))


def test_no_velocity_is_a_clear_error(tmp_path):
    w = standard_writer()
    for i in range(10):
        w.write("ATT", 1_000_000 + 100_000 * i, 0.0, 0.0, 0.0)
    with pytest.raises(TelemetryError, match=r"nv\.bin: no velocity in this log: none of XKF1, NKF1, GPS"):
        read_log(w.save(tmp_path / "nv.bin"))


def test_corrupt_header_bytes_are_counted_exactly(tmp_path):
    w = cycles(standard_writer(), 60)
    good = bytes(w.buf)
    att_len = 3 + 8 + 3 * 4
    # the 30th ATT message: find its header and wipe it
    att_id = w.types["ATT"][0]
    pos = [i for i in range(len(good) - 2) if good[i:i + 3] == bytes([0xA3, 0x95, att_id])]
    bad = bytearray(good)
    bad[pos[30]:pos[30] + 2] = b"\x00\x00"
    (tmp_path / "x.bin").write_bytes(bytes(bad))
    r = read_log(tmp_path / "x.bin").report
    assert r.counts["ATT"] == 59
    assert r.bad_bytes == att_len and r.bad_data == 1 and not r.truncated
    assert r.rows == 58          # the first ATT precedes the first XKF1 by 0.1 ms: outside the velocity span


def test_truncated_dataflash(tmp_path):
    w = cycles(standard_writer(), 30)
    (tmp_path / "t.bin").write_bytes(bytes(w.buf)[:-5])
    r = read_log(tmp_path / "t.bin").report
    assert r.truncated and "truncated" in r.format()
