"""A DataFlash log with one damaged message-type byte in the middle.

pymavlink's indexer stops at the first header of an unknown type, so without a sequential
read-on everything after one flipped byte was lost (60 % of center_0003.bin, reported only
as "bytes could not be read").  The import must keep the rest of the log and count exactly
the one damaged message."""
from __future__ import annotations

import numpy as np
from pymavlink import DFReader

from fgloc.telemetry import read_log
from tests.telemetry_dataflash import standard_writer
from tests.test_telemetry_dataflash import cycles

HEADER = b"\xa3\x95"


def _unknown_type(path) -> int:
    used = set(DFReader.DFReader_binary(str(path)).formats)
    return next(i for i in range(1, 255) if i not in used)


def _damage_type_byte(data: bytes, at: int, new_type: int) -> tuple[bytes, int, int]:
    """Replace the type byte of the first message header at or after ``at``; returns the
    damaged bytes, the header offset and the original type id."""
    i = data.index(HEADER, at)
    b = bytearray(data)
    old = b[i + 2]
    b[i + 2] = new_type
    return bytes(b), i, old


def test_one_damaged_type_byte_in_a_small_log(tmp_path):
    w = cycles(standard_writer(), 80)
    good = tmp_path / "good.bin"
    w.save(good)
    full = read_log(good)
    data = good.read_bytes()
    att_id = w.types["ATT"][0]
    att_len = 3 + 8 + 3 * 4
    # the 40th ATT header (half way through): its type byte becomes an id no FMT defines
    pos = [i for i in range(len(data) - 2) if data[i:i + 3] == bytes([0xA3, 0x95, att_id])]
    bad, i, old = _damage_type_byte(data, pos[40], _unknown_type(good))
    assert old == att_id
    (tmp_path / "bad.bin").write_bytes(bad)
    res = read_log(tmp_path / "bad.bin")
    r = res.report
    assert r.counts["ATT"] == full.report.counts["ATT"] - 1 == 79       # only the damaged one is lost
    assert r.bad_bytes == att_len and r.bad_data == 1 and not r.truncated
    assert r.rows == full.report.rows - 1
    assert res.telemetry.t[-1] == full.telemetry.t[-1]                   # the second half is read
    keep = ~np.isin(full.telemetry.t, res.telemetry.t)
    assert keep.sum() == 1                                               # the missing row is the damaged ATT's
    np.testing.assert_array_equal(res.telemetry.rpy, full.telemetry.rpy[~keep])


def test_one_damaged_type_byte_in_a_real_log(shared_data, tmp_path):
    src = shared_data / "mavlink" / "center_0003.bin"
    full = read_log(src)
    bad, i, old = _damage_type_byte(src.read_bytes(), 300000, _unknown_type(src))
    p = tmp_path / "flipped.bin"
    p.write_bytes(bad)
    res = read_log(p)
    r = res.report
    fmt_len = DFReader.DFReader_binary(str(src)).formats[old].len
    assert r.bad_bytes == fmt_len and r.bad_data == 1
    assert res.telemetry.t[-1] == full.telemetry.t[-1]
    assert full.report.rows - 1 <= r.rows <= full.report.rows
    common, ia, ib = np.intersect1d(full.telemetry.t, res.telemetry.t, return_indices=True)
    assert len(common) >= full.report.rows - 1
    np.testing.assert_array_equal(res.telemetry.rpy[ib], full.telemetry.rpy[ia])
    np.testing.assert_allclose(res.telemetry.v_ned[ib], full.telemetry.v_ned[ia], atol=1e-12)
