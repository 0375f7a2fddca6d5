"""Write small ArduPilot DataFlash (.bin) logs by hand, for the telemetry tests.

A DataFlash log is a stream of messages ``A3 95 <type>`` + packed body; FMT messages (type
128) define the other types: ``Type, Length, Name[4], Format[16], Columns[64]``.  Written here
with ``struct`` straight from that layout (not with fgloc code), so tests can build logs with
any message mix, EKF core, reboot or unit declaration.

Format characters used: Q uint64, B uint8, b int8, H uint16, I uint32, f float,
L int32 degrees*1e7 (pymavlink returns degrees), n char[4], N char[16], Z char[64].
"""
from __future__ import annotations

import struct
from pathlib import Path

HEAD = b"\xa3\x95"
_STRUCT = {"Q": "Q", "B": "B", "b": "b", "H": "H", "I": "I", "f": "f", "L": "i", "n": "4s", "N": "16s",
           "Z": "64s", "h": "h", "i": "i", "d": "d"}


class DataFlashWriter:
    """Collect FMT definitions and messages; ``bytes()`` gives the log."""

    def __init__(self):
        self.buf = bytearray()
        self.types: dict[str, tuple[int, str]] = {}
        self._next = 129
        self.define("FMT", "BBnNZ", "Type,Length,Name,Format,Columns", type_id=128)

    def define(self, name: str, fmt: str, columns: str, type_id: int | None = None) -> int:
        if type_id is None:
            type_id = self._next
            self._next += 1
        length = 3 + struct.calcsize("<" + "".join(_STRUCT[c] for c in fmt))
        self.types[name] = (type_id, fmt)
        body = struct.pack("<BB4s16s64s", type_id, length, name.encode(), fmt.encode(), columns.encode())
        self.buf += HEAD + bytes([128]) + body
        return type_id

    def write(self, name: str, *values) -> None:
        type_id, fmt = self.types[name]
        vals = []
        for c, v in zip(fmt, values, strict=True):
            if c == "L":
                v = int(round(v * 1e7))
            elif c in "nNZ":
                v = v.encode() if isinstance(v, str) else v
            vals.append(v)
        self.buf += HEAD + bytes([type_id]) + struct.pack("<" + "".join(_STRUCT[c] for c in fmt), *vals)

    def save(self, path) -> Path:
        path = Path(path)
        path.write_bytes(bytes(self.buf))
        return path


def standard_writer(with_units: bool = False) -> DataFlashWriter:
    """A writer with ATT, XKF1 (with core C), XKF4 (PI), GPS (with instance I), POS, CAM, TRIG
    defined the way ArduPilot 4.x names their columns."""
    w = DataFlashWriter()
    if with_units:
        w.define("UNIT", "QbZ", "TimeUS,Id,Label")
        w.define("FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds")
    w.define("ATT", "Qfff", "TimeUS,Roll,Pitch,Yaw")
    w.define("XKF1", "QBfff", "TimeUS,C,VN,VE,VD")
    w.define("XKF4", "QBb", "TimeUS,C,PI")
    w.define("GPS", "QBBIHfffLLf", "TimeUS,I,Status,GMS,GWk,Spd,GCrs,VZ,Lat,Lng,Alt")
    w.define("POS", "QLLf", "TimeUS,Lat,Lng,Alt")
    w.define("CAM", "QH", "TimeUS,Img")
    w.define("TRIG", "QH", "TimeUS,Img")
    return w
