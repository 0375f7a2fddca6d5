"""Damaged logs never give a traceback: read_log either imports (strictly increasing time,
finite values, damage reported) or raises TelemetryError naming the file."""
from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

from fgloc.errors import TelemetryError
from fgloc.flight import Telemetry
from fgloc.telemetry import read_log, write_tlog
from tests.telemetry_dataflash import standard_writer


def _tlog(tmp_path_factory):
    n = 60
    t = 1.0 + np.arange(n) * 0.2
    tel = Telemetry(t=t, v_ned=np.stack([np.sin(t), np.cos(t), 0 * t], -1),
                    rpy=np.stack([0.1 * np.sin(t), 0 * t, np.mod(t, 6.0) - 3.0], -1))
    return write_tlog(tel, tmp_path_factory.mktemp("fz") / "seed.tlog", unix_offset=1.6e9,
                      camera_times=[2.0, 3.0]).read_bytes()


def _bin():
    w = standard_writer()
    for i in range(60):
        us = 1_000_000 + 100_000 * i
        w.write("ATT", us, 1.0, 2.0, 300.0)
        w.write("XKF1", us + 10, 0, 1.0, 2.0, 3.0)
        w.write("XKF4", us + 10, 0, 0)
        if i % 10 == 0:
            w.write("GPS", us + 20, 0, 3, 1000 * i, 2300, 2.0, 45.0, 0.1, 10.0, 20.0, 30.0)
            w.write("CAM", us + 30, i)
    return bytes(w.buf)


mutation = st.tuples(
    st.sampled_from(["flip", "zero", "cut", "insert"]),
    st.floats(0.0, 1.0),
    st.integers(1, 400),
    st.integers(0, 255),
)


def _mutate(data: bytes, ops) -> bytes:
    b = bytearray(data)
    for kind, where, length, value in ops:
        if not b:
            break
        i = int(where * (len(b) - 1))
        if kind == "flip":
            b[i] ^= (value or 1)
        elif kind == "zero":
            b[i:i + length] = bytes(len(b[i:i + length]))
        elif kind == "cut":
            del b[i:]
        else:
            b[i:i] = bytes([value]) * length
    return bytes(b)


def _check(path):
    try:
        res = read_log(path)
    except TelemetryError as exc:
        assert path.name in str(exc)
        return
    tel = res.telemetry
    assert np.all(np.diff(tel.t) > 0)
    for a in (tel.t, tel.v_ned, tel.rpy):
        assert np.all(np.isfinite(a))
    assert np.all(np.abs(tel.rpy[:, 0]) <= np.pi + 1e-6) and np.all(np.abs(tel.rpy[:, 1]) <= np.pi / 2 + 1e-6)
    res.format()


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=st.lists(mutation, min_size=1, max_size=4))
def test_mutated_tlog(tmp_path_factory, ops):
    seed = getattr(test_mutated_tlog, "_seed", None)
    if seed is None:
        seed = test_mutated_tlog._seed = _tlog(tmp_path_factory)
    p = tmp_path_factory.mktemp("m") / "mutated.tlog"
    p.write_bytes(_mutate(seed, ops))
    _check(p)


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=st.lists(mutation, min_size=1, max_size=4))
def test_mutated_dataflash(tmp_path_factory, ops):
    p = tmp_path_factory.mktemp("m") / "mutated.bin"
    p.write_bytes(_mutate(_bin(), ops))
    _check(p)


def test_corrupt_format_length_does_not_hang(tmp_path):
    # found by the fuzz test above: a FMT whose Length is 0 made pymavlink's DataFlash reader
    # re-read the same bytes for ever; now that FMT is skipped and counted, and the messages
    # after it are read
    import struct
    import threading

    w = standard_writer()
    data = bytearray(w.buf)
    data += b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", 200, 0, b"ZZZ", b"", b"") + b"\xa3\x95\xc8"
    w.buf = bytearray()
    for i in range(20):
        w.write("ATT", 1_000_000 + i * 100_000, 0.0, 0.0, 0.0)
        w.write("XKF1", 1_000_000 + i * 100_000, 0, 1.0, 2.0, 3.0)
    p = tmp_path / "fmt0.bin"
    p.write_bytes(bytes(data + w.buf))
    outcome = []

    def run():
        try:
            outcome.append(read_log(p))
        except TelemetryError as exc:
            outcome.append(str(exc))

    th = threading.Thread(target=run, daemon=True)
    th.start()
    th.join(30)
    assert outcome, "read_log did not return within 30 s"
    report = outcome[0].report
    assert report.counts["ATT"] == 20 and report.rows >= 19
    assert any("1 message(s) with a corrupt format (length below 3 bytes) skipped" in n for n in report.notes)
    assert report.bad_data >= 1 and report.bad_bytes >= 89
