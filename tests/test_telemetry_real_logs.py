"""The four real autopilot logs in ../shared/data/mavlink/ (skipped when absent): values,
units and times asserted against pymavlink's own messages, read independently here."""
from __future__ import annotations

import collections

import numpy as np
import pytest
from pymavlink import mavutil

from fgloc.cli import main
from fgloc.flight import read_telemetry
from fgloc.telemetry import read_log

LOGS = ["vtol.tlog", "test.BIN", "center_0003.bin", "pilot_0004.BIN"]


def independent(path, types):
    """pymavlink's messages of ``types`` in log order: {type: [msg, ...]}."""
    conn = mavutil.mavlink_connection(str(path))
    out = collections.defaultdict(list)
    while (m := conn.recv_match(type=types)) is not None:
        out[m.get_type()].append(m)
    return out


def kept_in_order(t):
    """Indices of samples later than every earlier one (late packets removed)."""
    keep, hi = [], -np.inf
    for i, x in enumerate(t):
        if x > hi:
            keep.append(i)
            hi = x
    return np.array(keep)


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@pytest.fixture(scope="module")
def results(shared_data):
    return {name: read_log(shared_data / "mavlink" / name) for name in LOGS}


@pytest.fixture(scope="module")
def vtol_msgs(shared_data):
    return independent(shared_data / "mavlink" / "vtol.tlog",
                       ["ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "SYSTEM_TIME"])


def test_vtol_attitude_is_pymavlinks_attitude(results, vtol_msgs):
    res = results["vtol.tlog"]
    att = vtol_msgs["ATTITUDE"]
    assert res.report.counts["ATTITUDE"] == len(att) == 888
    by_ms = {m.time_boot_ms: m for m in att}
    tel = res.telemetry
    ms = np.round(tel.t * 1e3).astype(int)
    ref = np.array([[by_ms[k].roll, by_ms[k].pitch, by_ms[k].yaw] for k in ms])
    np.testing.assert_array_equal(tel.rpy[:, :2], ref[:, :2])           # radians, unchanged
    np.testing.assert_allclose(tel.rpy[:, 2], wrap(ref[:, 2]), atol=1e-15)
    assert np.all(np.diff(tel.t) > 0)
    assert tel.t[-1] - tel.t[0] > 200                                   # the 208 s flight
    t_att = np.array([m.time_boot_ms for m in att]) * 1e-3
    assert res.report.late["ATTITUDE"] == len(att) - len(kept_in_order(t_att)) == 2
    assert tel.source == "vtol.tlog"


def test_vtol_velocity_heading_position_units(results, vtol_msgs):
    res = results["vtol.tlog"]
    tel = res.telemetry
    assert res.report.used["velocity"] == "LOCAL_POSITION_NED"
    lpn = vtol_msgs["LOCAL_POSITION_NED"]
    t_l = np.array([m.time_boot_ms for m in lpn]) * 1e-3
    k = kept_in_order(t_l)
    v = np.array([[m.vx, m.vy, m.vz] for m in lpn])[k]
    ref = np.stack([np.interp(tel.t, t_l[k], v[:, i]) for i in range(3)], -1)
    np.testing.assert_allclose(tel.v_ned, ref, rtol=0, atol=1e-12)
    # GLOBAL_POSITION_INT, the other velocity source, agrees with it in m/s (it is cm/s on the wire)
    g = vtol_msgs["GLOBAL_POSITION_INT"]
    t_g = np.array([m.time_boot_ms for m in g]) * 1e-3
    kg = kept_in_order(t_g)
    vg = np.array([[m.vx, m.vy, m.vz] for m in g])[kg] * 0.01
    common = np.isin(np.round(t_g[kg], 3), np.round(t_l[k], 3))
    np.testing.assert_allclose(vg[common], v[np.isin(np.round(t_l[k], 3), np.round(t_g[kg][common], 3))],
                               atol=0.0101)          # ArduPilot truncates to whole cm/s
    # heading: hdg cdeg -> rad (interpolated the short way round), lat/lon degE7 -> deg, alt mm -> m
    gk = [g[j] for j in kg]
    hdg = np.unwrap(np.deg2rad([m.hdg / 100.0 for m in gk]))
    ref_h = np.mod(np.interp(tel.t, t_g[kg], hdg), 2 * np.pi)
    np.testing.assert_allclose(np.angle(np.exp(1j * (tel.heading - ref_h))), 0.0, atol=1e-9)
    lla = np.array([[np.deg2rad(m.lat * 1e-7), np.deg2rad(m.lon * 1e-7), m.alt * 1e-3] for m in gk])
    ref_p = np.stack([np.interp(tel.t, t_g[kg], lla[:, i]) for i in range(3)], -1)
    np.testing.assert_allclose(tel.lla, ref_p, atol=1e-9)
    assert -36 < np.rad2deg(tel.lla[0, 0]) < -35 and 149 < np.rad2deg(tel.lla[0, 1]) < 150     # Canberra, SITL's home


def test_vtol_unix_time_from_system_time(results, vtol_msgs):
    st = vtol_msgs["SYSTEM_TIME"]
    off = np.median([m.time_unix_usec * 1e-6 - m.time_boot_ms * 1e-3 for m in st])
    r = results["vtol.tlog"].report
    assert r.unix_offset_source == "SYSTEM_TIME"
    assert r.unix_offset == pytest.approx(off, abs=2e-3)
    assert 1533700000 < r.unix_offset + r.t_start < 1533800000           # 2018-08-08, the log's date


@pytest.mark.parametrize("name,vel", [("test.BIN", "NKF1"), ("center_0003.bin", "XKF1"),
                                      ("pilot_0004.BIN", "XKF1")])
def test_dataflash_attitude_and_velocity(results, shared_data, name, vel):
    res = results[name]
    tel = res.telemetry
    msgs = independent(shared_data / "mavlink" / name, ["ATT", vel, vel[:3] + "4"])
    att = msgs["ATT"]
    assert res.report.counts["ATT"] == len(att)
    assert res.report.used["attitude"] == "ATT" and res.report.used["velocity"] == vel
    by_t = {m.TimeUS: m for m in att}
    us = np.round(tel.t * 1e6).astype(np.int64)
    ref = np.array([[by_t[u].Roll, by_t[u].Pitch, by_t[u].Yaw] for u in us])
    np.testing.assert_allclose(tel.rpy[:, :2], np.deg2rad(ref[:, :2]), atol=1e-12)      # deg -> rad
    np.testing.assert_allclose(tel.rpy[:, 2], wrap(np.deg2rad(ref[:, 2])), atol=1e-12)   # 0..360 -> [-pi, pi)
    assert np.all((tel.rpy[:, 2] >= -np.pi) & (tel.rpy[:, 2] < np.pi))
    assert np.all(np.diff(tel.t) > 0)
    # EKF velocity of the primary core: these logs only ever report PI = 0
    assert {m.PI for m in msgs[vel[:3] + "4"]} == {0}
    ek = [m for m in msgs[vel] if getattr(m, "C", 0) == 0]
    t_e = np.array([m.TimeUS for m in ek]) * 1e-6
    v = np.array([[m.VN, m.VE, m.VD] for m in ek])
    ref_v = np.stack([np.interp(tel.t, t_e, v[:, i]) for i in range(3)], -1)
    np.testing.assert_allclose(tel.v_ned, ref_v, atol=1e-12)
    assert res.report.ekf_cores == {0: len(ek)}


def test_test_bin_yaw_is_north_west(results):
    # ArduPlane ATT.Yaw reads about 337 deg in this log: -23 deg in the spec's convention
    yaw = np.rad2deg(results["test.BIN"].telemetry.rpy[:, 2])
    assert np.all((yaw > -24) & (yaw < -22))
    assert results["test.BIN"].report.truncated                   # the file is the first 64 KiB


@pytest.mark.parametrize("name", LOGS)
def test_cli_on_every_real_log(results, shared_data, tmp_path, capsys, name):
    out = tmp_path / "telemetry.csv"
    assert main(["import-telemetry", str(shared_data / "mavlink" / name), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    for word in ("attitude", "velocity", "rows", "gaps", "dropped", "damage", "reboots"):
        assert word in text
    back = read_telemetry(out)
    ref = results[name].telemetry
    np.testing.assert_array_equal(back.t, ref.t)
    np.testing.assert_array_equal(back.v_ned, ref.v_ned)
    np.testing.assert_array_equal(back.rpy, ref.rpy)


def test_corrupted_copy_of_a_real_dataflash_log(results, shared_data, tmp_path):
    src = (shared_data / "mavlink" / "center_0003.bin").read_bytes()
    b = bytearray(src)
    b[300000:300500] = np.random.default_rng(7).integers(0, 256, 500, dtype=np.uint8).tobytes()
    p = tmp_path / "damaged.bin"
    p.write_bytes(bytes(b[:-777]))
    res = read_log(p)
    r = res.report
    assert r.bad_data >= 1 and r.bad_bytes >= 400 and r.truncated
    full = results["center_0003.bin"].telemetry
    assert full.t[0] <= res.telemetry.t[0] and res.telemetry.t[-1] <= full.t[-1]
    assert len(full.t) - 10 < r.rows < len(full.t)
    # rows away from the damage are the undamaged log's rows
    i = np.searchsorted(full.t, res.telemetry.t)
    same = np.isclose(full.t[np.clip(i, 0, len(full.t) - 1)], res.telemetry.t, atol=1e-9)
    assert same.mean() > 0.99
    np.testing.assert_allclose(res.telemetry.rpy[same], full.rpy[i[same]], atol=1e-12)


def test_truncated_copy_of_the_real_tlog(results, shared_data, tmp_path):
    src = (shared_data / "mavlink" / "vtol.tlog").read_bytes()
    p = tmp_path / "cut.tlog"
    p.write_bytes(src[: int(len(src) * 0.6) + 5])
    res = read_log(p)
    full = results["vtol.tlog"].telemetry
    assert res.report.t_end < full.t[-1] - 50
    n = res.report.rows
    np.testing.assert_array_equal(res.telemetry.t, full.t[:n])
    np.testing.assert_array_equal(res.telemetry.rpy, full.rpy[:n])
