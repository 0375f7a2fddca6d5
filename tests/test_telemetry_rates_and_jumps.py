"""Body rates on import (spec v2: MAVLink ATTITUDE rollspeed/pitchspeed/yawspeed, DataFlash IMU
GyrX/Y/Z or RATE) into Telemetry.rates_frd and telemetry.csv; and damaged DataFlash records that
pass the checksum-free parse but jump physically: dropped and counted."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.flight import Telemetry, read_telemetry
from fgloc.telemetry import read_log, write_tlog
from fgloc.telemetry.timeline import physical_jumps
from tests.telemetry_dataflash import standard_writer
from tests.test_telemetry_tlog import att, flight_events, lpn, tlog_bytes


def test_tlog_attitude_rates_reach_telemetry_csv(tmp_path, capsys):
    from pymavlink.dialects.v20 import ardupilotmega as mav2

    t = np.arange(0.0, 4.0, 0.1) + 1.0
    ev = []
    for ti in t:
        ev.append((ti, mav2.MAVLink_attitude_message(int(round(ti * 1e3)), 0.1, -0.05, 0.2,
                                                     0.3 * np.sin(ti), -0.2, 0.05 * ti)))
        ev.append((ti, lpn(ti, (1.0, 0.5, -0.2))))
    log = tmp_path / "f.tlog"
    log.write_bytes(tlog_bytes(ev))
    res = read_log(log)
    assert res.report.used["rates"] == "ATTITUDE"
    expect = np.column_stack([0.3 * np.sin(res.telemetry.t), np.full(len(res.telemetry.t), -0.2),
                              0.05 * res.telemetry.t])
    np.testing.assert_allclose(res.telemetry.rates_frd, expect, atol=1e-6)     # float32 in the message
    assert main(["import-telemetry", str(log), "--out", str(tmp_path / "telemetry.csv")]) == 0
    assert "rates     ATTITUDE" in capsys.readouterr().out
    back = read_telemetry(tmp_path / "telemetry.csv")
    np.testing.assert_array_equal(back.rates_frd, res.telemetry.rates_frd)


def test_rates_written_to_a_tlog_come_back_and_unknown_rates_stay_unknown(tmp_path):
    t = np.arange(0.0, 3.0, 0.2) + 2.0
    rates = np.column_stack([np.sin(t), np.cos(t), 0.1 * t])
    tel = Telemetry(t=t, v_ned=np.tile([1.0, 0.0, 0.0], (len(t), 1)), rpy=np.zeros((len(t), 3)), rates_frd=rates)
    back = read_log(write_tlog(tel, tmp_path / "a.tlog")).telemetry
    np.testing.assert_allclose(back.rates_frd, rates, atol=1e-6)
    none = read_log(write_tlog(Telemetry(t=t, v_ned=tel.v_ned, rpy=tel.rpy), tmp_path / "b.tlog"))
    assert none.telemetry.rates_frd is None and none.report.used["rates"] is None   # not zeros


def _dataflash_with(tmp_path, name, imu=False, rate=False, n=40, damage=None):
    w = standard_writer()
    if imu:
        w.define("IMU", "QBfff", "TimeUS,I,GyrX,GyrY,GyrZ")
    if rate:
        w.define("RATE", "Qfff", "TimeUS,R,P,Y")
    for i in range(n):
        t = 1.0 + 0.1 * i
        us = int(round(t * 1e6))
        roll = 5.0 + 2.0 * np.sin(t)
        w.write("ATT", us, roll + (172.0 if damage == ("ATT", i) else 0.0), -3.0, 90.0)
        w.write("XKF1", us + 100, 0, 2.0 + (40.0 if damage == ("XKF1", i) else 0.0), 0.5, -0.1)
        w.write("XKF4", us + 100, 0, 0)
        if imu:
            for k in (0, 1):                       # two IMUs: the first is used
                w.write("IMU", us + 50, k, 0.1 * t + k, -0.2, 0.3)
        if rate:
            w.write("RATE", us + 60, 10.0, -20.0, 30.0 * t)
    return w.save(tmp_path / name)


def test_dataflash_imu_gyro_rates(tmp_path):
    res = read_log(_dataflash_with(tmp_path, "imu.bin", imu=True))
    tel = res.telemetry
    assert res.report.used["rates"] == "IMU"
    # IMU samples 50 us after each ATT carry 0.1 * (their time - 50 us): interpolated exactly
    np.testing.assert_allclose(tel.rates_frd, np.column_stack([0.1 * (tel.t - 50e-6), np.full(len(tel.t), -0.2),
                                                               np.full(len(tel.t), 0.3)]), atol=1e-6)


def test_dataflash_rate_in_degrees_per_second(tmp_path):
    res = read_log(_dataflash_with(tmp_path, "rate.bin", rate=True))
    assert res.report.used["rates"] == "RATE"
    np.testing.assert_allclose(res.telemetry.rates_frd[:, :2], np.tile(np.deg2rad([10.0, -20.0]),
                                                                       (res.report.rows, 1)), atol=1e-6)
    np.testing.assert_allclose(res.telemetry.rates_frd[:, 2], np.deg2rad(30.0 * res.telemetry.t), atol=2e-4)


def test_a_damaged_attitude_record_is_dropped_and_counted(tmp_path):
    clean = read_log(_dataflash_with(tmp_path, "clean.bin"))
    res = read_log(_dataflash_with(tmp_path, "att.bin", damage=("ATT", 17)))
    assert res.report.jumps == {"ATT": 1} and not clean.report.jumps
    assert res.report.rows == clean.report.rows - 1
    assert np.max(np.abs(np.diff(res.telemetry.rpy[:, 0]))) < np.deg2rad(1.0)     # no 3 rad roll jump
    assert "1 ATT physical jump (damaged record)" in res.report.format()


def test_a_damaged_velocity_record_is_dropped_and_counted(tmp_path):
    res = read_log(_dataflash_with(tmp_path, "vel.bin", damage=("XKF1", 25)))
    assert res.report.jumps == {"XKF1": 1}
    np.testing.assert_allclose(res.telemetry.v_ned[:, 0], 2.0, atol=1e-6)        # 42 m/s for 0.1 s: gone


def test_physical_jumps_rule():
    t = np.arange(10) * 0.1
    x = np.zeros((10, 1))
    x[4] = 3.0                                    # out and back: one damaged record
    assert physical_jumps(t, x, 20.0).tolist() == [i == 4 for i in range(10)]
    step = np.zeros((10, 1))
    step[5:] = 3.0                                # a change that persists is kept
    assert not physical_jumps(t, step, 20.0).any()
    yaw = np.full((10, 1), np.pi - 0.01)
    yaw[5:] = -np.pi + 0.01                       # yaw crossing +-pi is not a jump
    assert not physical_jumps(t, yaw, 20.0, angular=True).any()
    first = np.zeros((10, 1))
    first[0] = 5.0
    assert physical_jumps(t, first, 20.0).tolist() == [i == 0 for i in range(10)]


def test_a_damaged_copy_of_a_real_log(shared_data, tmp_path):
    src = shared_data / "mavlink" / "pilot_0004.BIN"
    if not src.is_file():
        pytest.skip(f"{src} is not present")
    from pymavlink import DFReader

    data = bytearray(src.read_bytes())
    reader = DFReader.DFReader_binary(str(src))
    fmt = reader.formats[reader.name_to_id["ATT"]]
    att_id, length = fmt.type, fmt.len
    starts = [i for i in range(len(data) - length) if data[i] == 0xA3 and data[i + 1] == 0x95 and data[i + 2] == att_id]
    k = starts[len(starts) // 2]
    col = fmt.colhash["Roll"]
    off = 3 + sum(struct.calcsize("<" + DFReader.FORMAT_TO_STRUCT[c][0]) for c in fmt.format[:col])
    code, mult, _ = DFReader.FORMAT_TO_STRUCT[fmt.format[col]]
    raw = struct.unpack_from("<" + code, data, k + off)[0]
    jump = np.degrees(3.0) / (mult or 1.0)                 # a roll jump of 3 rad, in the field's units
    struct.pack_into("<" + code, data, k + off, type(raw)(raw + (round(jump) if isinstance(raw, int) else jump)))
    (tmp_path / "damaged.BIN").write_bytes(bytes(data))
    clean = read_log(src)
    res = read_log(tmp_path / "damaged.BIN")
    assert res.report.jumps == {"ATT": 1} and not clean.report.jumps
    assert np.max(np.abs(np.diff(res.telemetry.rpy[:, 0]))) < 0.5


def test_dataflash_damage_is_counted_without_touching_file_descriptors(tmp_path, capfd, monkeypatch):
    w = standard_writer()
    for i in range(60):
        w.write("ATT", 1_000_000 + 100_000 * i, 1.0, 2.0, 3.0)
        w.write("XKF1", 1_000_100 + 100_000 * i, 0, 1.0, 2.0, 3.0)
    data = bytearray(w.buf)
    att_id = w.types["ATT"][0]
    pos = [i for i in range(len(data) - 2) if data[i:i + 3] == bytes([0xA3, 0x95, att_id])]
    data[pos[20]:pos[20] + 2] = b"\x00\x00"                   # one wiped header: 23 bad bytes
    (tmp_path / "d.bin").write_bytes(bytes(data))

    import os

    touched = []
    real_dup2 = os.dup2

    def recording_dup2(fd, fd2, *args, **kwargs):
        touched.append(fd2)
        return real_dup2(fd, fd2, *args, **kwargs)

    monkeypatch.setattr(os, "dup2", recording_dup2)
    r = read_log(tmp_path / "d.bin").report
    monkeypatch.undo()
    assert not [fd for fd in touched if fd in (1, 2)]          # no process-wide redirection
    out, err = capfd.readouterr()                              # what reached file descriptors 1 and 2
    assert out == "" and err == ""                             # pymavlink's diagnostics went nowhere
    assert r.bad_bytes == 3 + 8 + 3 * 4 and r.bad_data == 1 and r.counts["ATT"] == 59
