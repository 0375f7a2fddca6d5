"""Read telemetry from real autopilot logs with pymavlink: MAVLink ``.tlog`` and DataFlash ``.bin``.

:func:`read_log` returns a :class:`~fgloc.telemetry.report.TelemetryImport`: the spec's
telemetry (:class:`fgloc.flight.Telemetry`, ``source`` = the file name) and a report of what
was used, dropped and found.  The steps:

1. *Scan* the log once with pymavlink's public readers (tlog: ``mavutil.mavlogfile`` with
   robust parsing, corrupt chunks come back as ``BAD_DATA`` and are counted; DataFlash:
   ``DFReader.DFReader_binary`` indexed by pymavlink's Python indexer, ``recv_match`` for the
   wanted types, then ``recv_msg`` from where the index stops).  DataFlash damage is counted
   from the messages' offsets: bytes inside no message, in contiguous chunks; a FMT with a
   length below its header is skipped and counted.  pymavlink's own prints are discarded at
   the Python level, never parsed, and no file descriptor is redirected.  The log kind is
   sniffed from the first bytes, not the file name.
2. *Convert* each message to the spec's units (table in :mod:`fgloc.telemetry.sources`),
   dropping samples with non-finite or implausible values (counted per message), and
   damaged records that jump physically -- attitude or velocity leaving its neighbours
   faster than the airframe can and coming straight back (counted as ``jumps``).
3. *Choose* a source per quantity by the configured priority (first with >= 2 valid samples).
4. *Boots*: the attitude stream is split where the autopilot clock restarts
   (:func:`~fgloc.telemetry.timeline.split_boots`); late packets are dropped; the boot
   with the most attitude samples is used and every other stream keeps the boot that sits
   in the same stretch of the log.
5. *Merge on the attitude time base*: one row per attitude sample (attitude is never
   interpolated), velocity and body rates p, q, r (spec v2) linearly interpolated at
   attitude times.  Attitude rows outside
   the velocity span are dropped, and so are rows whose bracketing velocity samples are
   more than ``max_gap`` apart - the gap stays visible (and is reported) instead of being
   bridged by a straight line.  Heading and position are optional columns: interpolated
   likewise, left out (with a note) when their source does not cover the rows.
6. *Clock*: Unix offset from SYSTEM_TIME (tlog) or DataFlash GPS week time; camera trigger
   times from CAMERA_FEEDBACK / CAMERA_TRIGGER / CAM / TRIG.

XKF1/NKF1 carry one sample per EKF core and cycle: the primary core is used, following the
``PI`` field of XKF4/NKF4 in log order (so a lane switch is followed), unless
``ekf_core`` in the config fixes a core.
"""
from __future__ import annotations

import collections
import contextlib
import io
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fgloc.errors import TelemetryError
from fgloc.fileio import MAX_LOG_BYTES, check_regular
from fgloc.flightdata import Telemetry
from fgloc.telemetry import timeline as tl
from fgloc.telemetry.report import CameraTriggers, ImportReport, TelemetryImport
from fgloc.telemetry.sources import (DATAFLASH, DATAFLASH_UNITS, TLOG, UNIX_USEC_THRESHOLD, TelemetryConfig,
                                     deg_attitude, gps_unix_time, gps_velocity, load_telemetry_config,
                                     quaternion_attitude)

DATAFLASH_MAGIC = b"\xa3\x95"
_EPS = 1e-6


@dataclass
class _Stream:
    """One message's samples in spec units: log positions, times (s), values (n, k)."""

    name: str
    arrival: np.ndarray
    t: np.ndarray
    values: np.ndarray
    n_bad: int = 0
    extra: dict = field(default_factory=dict)

    def take(self, idx) -> "_Stream":
        return _Stream(self.name, self.arrival[idx], self.t[idx], self.values[idx], self.n_bad,
                       {k: v[idx] for k, v in self.extra.items()})

    def __len__(self):
        return len(self.t)


def _valid_stream(name, a, t, values, valid) -> _Stream:
    """The samples of raw rows ``a`` (arrival in column 0) whose ``valid`` flag is set and whose
    time ``t`` (n,) and ``values`` (n, k) are finite (t >= 0); the others are counted in ``n_bad``."""
    valid = valid & np.isfinite(t) & (t >= 0) & np.all(np.isfinite(values), axis=1)
    s = _Stream(name, a[:, 0].astype(int), t, values).take(np.flatnonzero(valid))
    s.n_bad = int(len(valid) - np.count_nonzero(valid))
    return s


# =============================================================================== scanning
@contextlib.contextmanager
def _discard_prints():
    """pymavlink reports what it skips with ``print()``: discard those lines at the Python level
    (this block's ``sys.stdout`` / ``sys.stderr``; no file descriptor is touched).  They are
    never parsed -- damage is counted from the messages' offsets."""
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        yield


def _rows_to_array(rows, width):
    return np.asarray(rows, dtype=float).reshape(-1, width)


_TLOG_FIELDS = {
    "ATTITUDE": ("time_boot_ms", "roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"),
    "ATTITUDE_QUATERNION": ("time_boot_ms", "q1", "q2", "q3", "q4"),
    "LOCAL_POSITION_NED": ("time_boot_ms", "vx", "vy", "vz"),
    "GLOBAL_POSITION_INT": ("time_boot_ms", "vx", "vy", "vz", "lat", "lon", "alt", "hdg"),
    "SYSTEM_TIME": ("time_boot_ms", "time_unix_usec"),
    "CAMERA_FEEDBACK": ("time_usec", "img_idx"),
    "CAMERA_TRIGGER": ("time_usec", "seq"),
}


def _scan_tlog(path: Path, config: TelemetryConfig):
    """Raw rows per wanted message: arrays (n, 3 + fields) of [arrival, sysid, compid, fields...]."""
    from pymavlink import mavutil

    rows = collections.defaultdict(list)
    counts = collections.Counter()
    n_msgs = bad_chunks = bad_bytes = 0
    tail = 0
    with _discard_prints():
        try:
            conn = mavutil.mavlogfile(str(path), robust_parsing=True)
        except Exception as exc:  # pymavlink's own errors on unreadable files
            raise TelemetryError(f"{path}: cannot open as a MAVLink log ({exc})") from None
        try:
            while True:
                try:
                    msg = conn.recv_msg()
                except Exception:  # pymavlink failed on a damaged frame: count it, go on
                    bad_chunks += 1
                    continue
                if msg is None:
                    break
                n_msgs += 1
                ty = msg.get_type()
                if ty == "BAD_DATA":
                    bad_chunks += 1
                    bad_bytes += len(getattr(msg, "data", b"") or b"")
                    continue
                counts[ty] += 1
                f = _TLOG_FIELDS.get(ty)
                if f is not None:
                    rows[ty].append((n_msgs, msg.get_srcSystem(), msg.get_srcComponent())
                                    + tuple(getattr(msg, k) for k in f))
            try:
                tail = int(conn.mav.buf_len())
            except Exception:
                tail = 0
        finally:
            with contextlib.suppress(Exception):
                conn.close()
    data = {k: _rows_to_array(v, 3 + len(_TLOG_FIELDS[k])) for k, v in rows.items()}
    # the vehicle: the (system, component) sending the most attitude messages
    votes = collections.Counter()
    for k in ("ATTITUDE", "ATTITUDE_QUATERNION"):
        if k in data:
            for s, c in data[k][:, 1:3].astype(int):
                if config.system_id is None or s == config.system_id:
                    votes[(int(s), int(c))] += 1
    system = votes.most_common(1)[0][0] if votes else None
    streams = {}
    for k, a in data.items():
        if system is not None:
            keep = a[:, 1] == system[0]
            if k not in ("CAMERA_FEEDBACK", "CAMERA_TRIGGER"):
                keep &= a[:, 2] == system[1]
            a = a[keep]
        streams[k] = a
    meta = dict(n_messages=n_msgs, counts=dict(counts), bad_data=bad_chunks,
                bad_bytes=bad_bytes + tail, truncated=tail > 0, system=system, notes=[])
    if tail:
        meta["notes"].append(f"the last {tail} bytes are an incomplete message (truncated log)")
    return streams, meta


def _tlog_streams(raw, config: TelemetryConfig):
    """tlog raw arrays -> {quantity: {message: _Stream}} in spec units, plus clock streams."""
    out = {q: {} for q in QUANTITIES}
    clock = {}

    if "ATTITUDE" in raw:
        a = raw["ATTITUDE"]
        rpy = a[:, 4:7]
        ok = (np.abs(rpy[:, 0]) <= np.pi + _EPS) & (np.abs(rpy[:, 1]) <= np.pi / 2 + _EPS) \
            & (np.abs(rpy[:, 2]) <= 2 * np.pi + _EPS)
        from fgloc.frames import wrap_angle
        rpy = np.column_stack([rpy[:, :2], wrap_angle(rpy[:, 2])])
        out["attitude"]["ATTITUDE"] = _valid_stream("ATTITUDE", a, a[:, 3] * 1e-3, rpy, ok)
        pqr = a[:, 7:10]                                    # rollspeed, pitchspeed, yawspeed: FRD, rad/s
        out["rates"]["ATTITUDE"] = _valid_stream("ATTITUDE", a, a[:, 3] * 1e-3, pqr,
                                                 np.all(np.abs(pqr) <= config.max_angular_rate, axis=1))
    if "ATTITUDE_QUATERNION" in raw:
        a = raw["ATTITUDE_QUATERNION"]
        q = a[:, 4:8]
        nq = np.linalg.norm(q, axis=1)
        ok = np.isfinite(nq) & (np.abs(nq - 1.0) < 0.05)
        qs = np.where(ok[:, None], q, [1.0, 0.0, 0.0, 0.0])
        out["attitude"]["ATTITUDE_QUATERNION"] = _valid_stream("ATTITUDE_QUATERNION", a, a[:, 3] * 1e-3,
                                                               quaternion_attitude(qs), ok)
    if "LOCAL_POSITION_NED" in raw:
        a = raw["LOCAL_POSITION_NED"]
        v = a[:, 4:7]
        out["velocity"]["LOCAL_POSITION_NED"] = _valid_stream("LOCAL_POSITION_NED", a, a[:, 3] * 1e-3, v,
                                                              np.all(np.abs(v) <= config.max_speed, axis=1))
    if "GLOBAL_POSITION_INT" in raw:
        a = raw["GLOBAL_POSITION_INT"]
        t = a[:, 3] * 1e-3
        v = a[:, 4:7] * 0.01                                    # cm/s -> m/s
        out["velocity"]["GLOBAL_POSITION_INT"] = _valid_stream("GLOBAL_POSITION_INT", a, t, v,
                                                               np.all(np.abs(v) <= config.max_speed, axis=1))
        hdg = a[:, 10]
        out["heading"]["GLOBAL_POSITION_INT"] = _valid_stream("GLOBAL_POSITION_INT", a, t,
                                                              np.deg2rad(hdg * 0.01)[:, None],  # cdeg -> rad
                                                              (hdg >= 0) & (hdg < 36000))  # 65535 = unknown
        lla = np.column_stack([a[:, 7] * 1e-7, a[:, 8] * 1e-7, a[:, 9] * 1e-3])  # degE7, mm
        fix = ~((a[:, 7] == 0) & (a[:, 8] == 0))
        out["position"]["GLOBAL_POSITION_INT"] = _valid_stream("GLOBAL_POSITION_INT", a, t, lla,
                                                               fix & _lla_ok(lla))
    if "SYSTEM_TIME" in raw:
        a = raw["SYSTEM_TIME"]
        clock["SYSTEM_TIME"] = _valid_stream("SYSTEM_TIME", a, a[:, 3] * 1e-3, (a[:, 4] * 1e-6)[:, None],
                                             a[:, 4] > 0)
    for name in ("CAMERA_FEEDBACK", "CAMERA_TRIGGER"):
        if name in raw:
            a = raw[name]
            clock[name] = _Stream(name, a[:, 0].astype(int), a[:, 3] * 1e-6, a[:, 4:5])
    return out, clock


def _lla_ok(lla):
    return (np.abs(lla[:, 0]) <= 90) & (np.abs(lla[:, 1]) <= 180) & (np.abs(lla[:, 2]) < 1e5)


_DF_WANTED = ("ATT", "AHR2", "XKF1", "NKF1", "XKF6", "NKF6", "XKF4", "NKF4", "GPS", "GPS2", "POS", "CAM", "TRIG",
              "IMU", "IMU2", "RATE")
#: The quantities a log can feed (TelemetryConfig fields of the same names).
QUANTITIES = ("attitude", "velocity", "heading", "position", "rates")


def _df_time(m):
    t = getattr(m, "TimeUS", None)
    if t is not None:
        return t * 1e-6
    t = getattr(m, "TimeMS", None)
    return t * 1e-3 if t is not None else float("nan")


_FMT_HEAD = b"\xa3\x95\x80"
_FMT_LEN = 89


def _corrupt_formats(data: bytes) -> list[int]:
    """Offsets of FMT messages that declare a Length below the 3 header bytes (named in ASCII,
    so a chance ``A3 95 80`` inside another message's body is not taken for one).  pymavlink's
    indexer would step by that length -- by nothing, for 0 -- and loop for ever."""
    out = []
    i = data.find(_FMT_HEAD)
    while 0 <= i <= len(data) - _FMT_LEN:
        name = data[i + 5:i + 9]
        if data[i + 4] < 3 and all(32 <= c < 127 or c == 0 for c in name):
            out.append(i)
        i = data.find(_FMT_HEAD, i + 1)
    return out


@contextlib.contextmanager
def _dataflash_reader(path: Path):
    """A ``pymavlink.DFReader.DFReader_binary`` on ``path`` (its public interface), indexed by
    pymavlink's Python indexer (``PYMAVLINK_FAST_INDEX=0``: the compiled one writes its
    diagnostics straight to file descriptor 2).  Yields (reader, corrupt FMT count): a log
    with FMT messages of Length < 3 is read from a temporary copy where their headers are
    blanked (they become skipped bytes)."""
    from pymavlink import DFReader

    data = path.read_bytes()
    corrupt = _corrupt_formats(data)
    tmp = None
    source = path
    if corrupt:
        fixed = bytearray(data)
        for i in corrupt:
            fixed[i:i + 2] = b"\x00\x00"
        fd, tmp = tempfile.mkstemp(prefix=".fgloc-df-", suffix=".bin")
        with os.fdopen(fd, "wb") as f:
            f.write(fixed)
        source = Path(tmp)
    del data
    saved = os.environ.get("PYMAVLINK_FAST_INDEX")
    os.environ["PYMAVLINK_FAST_INDEX"] = "0"
    reader = None
    try:
        try:
            reader = DFReader.DFReader_binary(str(source))
        except Exception as exc:
            raise TelemetryError(f"{path}: cannot read as a DataFlash log ({exc})") from None
        finally:
            if saved is None:
                os.environ.pop("PYMAVLINK_FAST_INDEX", None)
            else:
                os.environ["PYMAVLINK_FAST_INDEX"] = saved
        yield reader, len(corrupt)
    finally:
        if reader is not None:
            with contextlib.suppress(Exception):
                reader.close()
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def _index_coverage(reader) -> tuple[int, int, int, int]:
    """(end of the indexed messages, bytes in them, bytes before that end in no message, number
    of such gaps) from the reader's index (``offsets``, ``counts``, ``formats``)."""
    starts, lengths = [], []
    for i in range(256):
        if reader.counts[i] and i in reader.formats:
            o = np.asarray(reader.offsets[i][: int(reader.counts[i])], np.int64)
            starts.append(o)
            lengths.append(np.full(len(o), int(reader.formats[i].len), np.int64))
    if not starts:
        return 0, 0, 0, 0
    st = np.concatenate(starts)
    ln = np.concatenate(lengths)
    order = np.argsort(st, kind="stable")
    st, ln = st[order], ln[order]
    ends = np.maximum.accumulate(st + ln)
    gaps = st[1:] - ends[:-1]
    gaps = np.concatenate([[st[0]], gaps[gaps > 0]])
    gaps = gaps[gaps > 0]
    return int(ends[-1]), int(ln.sum()), int(gaps.sum()), int(len(gaps))


def _scan_dataflash(path: Path, config: TelemetryConfig):
    rows = collections.defaultdict(list)
    n = 0
    stuck = 0
    with _discard_prints(), _dataflash_reader(path) as (reader, corrupt_fmts):
        names = reader.name_to_id
        fmts = {name: reader.formats[i] for name, i in names.items() if i in reader.formats}
        _check_units(path, fmts)
        has_core = {k: ("C" in fmts[k].columns) for k in ("XKF1", "NKF1", "XKF4", "NKF4") if k in fmts}
        has_inst = "GPS" in fmts and "I" in fmts["GPS"].columns
        has_imu_inst = "IMU" in fmts and "I" in fmts["IMU"].columns
        wanted = [k for k in _DF_WANTED if k in names]
        counts = {name: int(reader.counts[i]) for name, i in names.items() if reader.counts[i]}
        index_end, indexed, gap_bytes, gap_chunks = _index_coverage(reader)
        data_len = int(reader.data_len)
        tail_counts: collections.Counter = collections.Counter()
        tail_bytes = tail_skipped = 0
        tail_chunks = 0                                # runs of bytes the read-on skipped

        def take(m):
            nonlocal n
            n += 1
            ty = m.get_type()
            t = _df_time(m)
            g = lambda k, d=np.nan: getattr(m, k, d)  # noqa: E731
            if ty in ("ATT", "AHR2"):
                rows[ty].append((n, t, g("Roll"), g("Pitch"), g("Yaw")))
            elif ty in ("XKF1", "NKF1", "XKF6", "NKF6"):
                base = ty[:3] + "1"
                core = g("C", 0) if has_core.get(base) else (1 if ty.endswith("6") else 0)
                rows[base].append((n, t, core, g("VN"), g("VE"), g("VD")))
            elif ty in ("XKF4", "NKF4"):
                rows[ty].append((n, t, g("C", 0), g("PI", 0)))
            elif ty in ("GPS", "GPS2"):
                inst = g("I", 0) if has_inst else (1 if ty == "GPS2" else 0)
                rows["GPS"].append((n, t, inst, g("Status", 0), g("Spd"), g("GCrs"), g("VZ"),
                                    g("Lat"), g("Lng"), g("Alt"), g("GWk", 0), g("GMS", 0)))
            elif ty == "POS":
                rows[ty].append((n, t, g("Lat"), g("Lng"), g("Alt")))
            elif ty in ("CAM", "TRIG"):
                rows[ty].append((n, t, g("Img", n)))
            elif ty in ("IMU", "IMU2"):
                inst = g("I", 0) if has_imu_inst else (1 if ty == "IMU2" else 0)
                rows["IMU"].append((n, t, inst, g("GyrX"), g("GyrY"), g("GyrZ")))
            elif ty == "RATE":
                rows[ty].append((n, t, g("R"), g("P"), g("Y")))

        # the indexed pass: every wanted message up to where pymavlink's indexer stopped
        while True:
            try:
                m = reader.recv_match(type=wanted)
            except Exception:
                break
            if m is None:
                break
            take(m)
        # the indexer stops at the first header of an unknown type (one damaged type byte), so
        # the rest of the log would be lost: read on from there message by message (the
        # sequential parse skips unknown bytes), counting what it skips from the offsets
        reader.offset = index_end
        reader.remaining = data_len - index_end
        while data_len - reader.offset >= 3:
            start = reader.offset
            try:
                m = reader.recv_msg()
            except Exception:
                break
            if m is None:
                break
            if reader.offset <= start:                 # a format that does not advance: stop here
                stuck += 1
                break
            skip = reader.offset - start - m.fmt.len
            if skip > 0:
                tail_skipped += skip
                tail_chunks += 1
            tail_bytes += m.fmt.len
            tail_counts[m.get_type()] += 1
            if m.get_type() in _DF_WANTED:
                take(m)
    for name, k in tail_counts.items():
        counts[name] = counts.get(name, 0) + k
    n_total = sum(counts.values())
    skipped = gap_bytes + tail_skipped
    chunks = gap_chunks + tail_chunks
    unread = data_len - indexed - tail_bytes - skipped
    meta = dict(n_messages=n_total, counts=counts, bad_data=chunks, bad_bytes=skipped + max(unread, 0),
                truncated=unread < 0, system=None, notes=[])
    if unread < 0:
        meta["notes"].append(f"the last message is cut short by {-unread} bytes (truncated log)")
    if unread > 0:
        meta["notes"].append(f"{unread} bytes could not be read as messages (unknown message type or "
                             "damaged data, at the end or after a corrupt header)")
    if stuck or corrupt_fmts:
        meta["bad_data"] += stuck + corrupt_fmts
        meta["notes"].append(f"{stuck + corrupt_fmts} message(s) with a corrupt format (length below 3 bytes) skipped")
    if skipped:
        meta["notes"].append(f"{skipped} corrupt bytes in {chunks} chunk(s) skipped")
    widths = {"ATT": 5, "AHR2": 5, "XKF1": 6, "NKF1": 6, "XKF4": 4, "NKF4": 4, "GPS": 12, "POS": 5, "CAM": 3, "TRIG": 3,
              "IMU": 6, "RATE": 5}
    return {k: _rows_to_array(v, widths[k]) for k, v in rows.items()}, meta


def _check_units(path, fmts):
    """Refuse a DataFlash log that declares other units than fgloc converts from."""
    for name, fields in DATAFLASH_UNITS.items():
        fmt = fmts.get(name)
        units = getattr(fmt, "units", None) if fmt is not None else None
        if not units:
            continue
        for col, allowed in fields.items():
            if col in fmt.colhash:
                u = units[fmt.colhash[col]]
                if u and u not in allowed:
                    raise TelemetryError(
                        f"{path}: {name}.{col} is logged in '{u}', expected {' or '.join(allowed)}; "
                        "not converting with a guessed factor")


def _df_streams(raw, config: TelemetryConfig):
    out = {q: {} for q in QUANTITIES}
    clock = {}
    ekf_cores = {}

    def mk(name, a, values, valid):          # DataFlash rows: [arrival, t, fields...]
        return _valid_stream(name, a, a[:, 1], values, valid)

    for name in ("ATT", "AHR2"):
        if name in raw:
            a = raw[name]
            ok = (np.abs(a[:, 2]) <= 180 + _EPS) & (np.abs(a[:, 3]) <= 90 + _EPS) & (np.abs(a[:, 4]) <= 360 + _EPS)
            out["attitude"][name] = mk(name, a, deg_attitude(a[:, 2], a[:, 3], a[:, 4]), ok)  # deg -> rad
    for name in ("XKF1", "NKF1"):
        if name not in raw:
            continue
        a = raw[name]
        core = a[:, 2].astype(int)
        if config.ekf_core is not None:
            use = core == config.ekf_core
        else:
            pi_rows = raw.get(name[:3] + "4")
            if pi_rows is not None and len(pi_rows):
                # primary core in force at each sample: the PI of the latest XKF4/NKF4 before it
                # in log order (the first one before any), so a lane switch is followed
                k = np.searchsorted(pi_rows[:, 0], a[:, 0], side="right") - 1
                primary = pi_rows[np.clip(k, 0, None), 3].astype(int)
            else:
                primary = np.zeros(len(a), int)
            use = core == primary
        cores = collections.Counter(core[use].tolist())
        ekf_cores[name] = dict(sorted(cores.items()))
        a = a[use]
        v = a[:, 3:6]
        out["velocity"][name] = mk(name, a, v, np.all(np.abs(v) <= config.max_speed, axis=1))
    if "GPS" in raw:
        a = raw["GPS"]
        a = a[a[:, 2] == config.gps_instance]
        fix = a[:, 3] >= config.gps_min_status
        v = gps_velocity(a[:, 4], a[:, 5], a[:, 6])
        ok = np.all(np.abs(v) <= config.max_speed, axis=1)
        out["velocity"]["GPS"] = mk("GPS", a, v, fix & ok)
        lla = a[:, 7:10]
        out["position"]["GPS"] = mk("GPS", a, lla, fix & _lla_ok(lla) & ~((lla[:, 0] == 0) & (lla[:, 1] == 0)))
        week_ok = fix & (a[:, 10] > 0)
        unix = gps_unix_time(a[:, 10], a[:, 11], config.gps_leap_seconds)
        clock["GPS"] = mk("GPS", a, unix[:, None], week_ok)
    if "POS" in raw:
        a = raw["POS"]
        lla = a[:, 2:5]
        out["position"]["POS"] = mk("POS", a, lla, _lla_ok(lla) & ~((lla[:, 0] == 0) & (lla[:, 1] == 0)))
    for name in ("CAM", "TRIG"):
        if name in raw:
            a = raw[name]
            clock[name] = _Stream(name, a[:, 0].astype(int), a[:, 1], a[:, 2:3])
    if "IMU" in raw:                                         # the first IMU: gyro rad/s, FRD
        a = raw["IMU"]
        a = a[a[:, 2] == 0]
        g = a[:, 3:6]
        out["rates"]["IMU"] = mk("IMU", a, g, np.all(np.abs(g) <= config.max_angular_rate, axis=1))
    if "RATE" in raw:                                        # achieved body rates, deg/s -> rad/s
        a = raw["RATE"]
        g = np.deg2rad(a[:, 2:5])
        out["rates"]["RATE"] = mk("RATE", a, g, np.all(np.abs(g) <= config.max_angular_rate, axis=1))
    return out, clock, ekf_cores


# =============================================================================== assembling
def _select_boot(stream: _Stream, config, a_range=None):
    """Split ``stream`` into boots; keep the boot overlapping ``a_range`` (log positions) most,
    or the one with most samples.  Returns (kept stream, labels, segments, chosen index)."""
    labels = tl.split_boots(stream.t, config.reboot_min_span)
    segs = tl.segments(stream.t, labels)
    if not segs:
        return stream.take(np.array([], int)), labels, segs, None
    if a_range is None:
        k = tl.longest(segs)
    else:
        k = tl.best_overlap(segs, stream.arrival, *a_range)
        if k is None:
            return stream.take(np.array([], int)), labels, segs, None
    return stream.take(segs[k].index), labels, segs, k


def _assemble(path: Path, kind: str, streams, clock, meta, config: TelemetryConfig, ekf_cores):
    order = TLOG if kind == "tlog" else DATAFLASH
    notes = list(meta["notes"])
    late, dups, spikes, bad, other, jumps = {}, {}, {}, {}, {}, {}
    available = {}
    used = {}

    def account(s, labels, segs, k):
        # one message can feed several quantities (GLOBAL_POSITION_INT): count it once
        def put(d, n):
            d[s.name] = max(d.get(s.name, 0), int(n))
        put(late, np.count_nonzero(labels == tl.LATE))
        put(dups, np.count_nonzero(labels == tl.DUPLICATE))
        put(spikes, np.count_nonzero(labels == tl.SPIKE))
        if k is not None:
            put(other, sum(len(sg.index) for i, sg in enumerate(segs) if i != k))
        put(bad, s.n_bad)

    def candidates(q):
        names = [m for m in getattr(config, q) if m in order[q]]
        available[q] = {m: len(streams[q][m]) for m in names if m in streams[q] and len(streams[q][m])}
        for m in names:
            if m in streams[q] and streams[q][m].n_bad:
                bad[m] = max(bad.get(m, 0), streams[q][m].n_bad)
        return [streams[q][m] for m in names if m in streams[q]]

    def drop_jumps(s, q):
        """Damaged records that jump physically (attitude, velocity): dropped and counted."""
        limit = {"attitude": config.max_angular_rate, "velocity": config.max_acceleration}.get(q)
        if limit is None or len(s) < 3:
            return s
        jump = tl.physical_jumps(s.t, s.values, limit, angular=(q == "attitude"))
        if np.any(jump):
            jumps[s.name] = jumps.get(s.name, 0) + int(np.count_nonzero(jump))
            s = s.take(np.flatnonzero(~jump))
        return s

    # ---- attitude: the first source with >= 2 valid samples; its boots define the flight
    att = None
    for s in candidates("attitude"):
        if len(s) >= 2:
            kept, labels, segs, k = _select_boot(s, config)
            account(s, labels, segs, k)
            kept = drop_jumps(kept, "attitude")
            if len(kept) >= 2:
                att, att_labels, att_segs, att_k = kept, labels, segs, k
                break
    if att is None:
        raise TelemetryError(f"{path}: no attitude in this log: none of "
                             f"{', '.join(m for m in config.attitude if m in order['attitude']) or '(no sources for this log kind)'}"
                             f" has 2 valid samples ({_holds(meta)})")
    used["attitude"] = att.name
    a_range = (int(att.arrival[0]), int(att.arrival[-1]))
    # the stretch of the log that belongs to this boot: up to the neighbouring boots' samples
    # (events without a boot-clock time, camera triggers, are assigned by log position)
    all_att = streams["attitude"][att.name]                    # every boot of the chosen source
    before = all_att.arrival[(att_labels >= 0) & (att_labels < att_k)]
    after = all_att.arrival[att_labels > att_k]
    boot_bounds = (int(before.max()) if len(before) else -1, int(after.min()) if len(after) else np.inf)

    def pick(q, min_n=2):
        for s in candidates(q):
            if len(s) < min_n:
                continue
            kept, labels, segs, k = _select_boot(s, config, a_range)
            account(s, labels, segs, k)
            kept = drop_jumps(kept, q)
            if len(kept) >= min_n:
                return kept
        return None

    vel = pick("velocity")
    if vel is None:
        raise TelemetryError(f"{path}: no velocity in this log: none of "
                             f"{', '.join(m for m in config.velocity if m in order['velocity'])}"
                             f" has 2 valid samples in the boot used ({_holds(meta)})")
    used["velocity"] = vel.name

    # ---- one time base: attitude times inside the velocity span, not inside velocity gaps
    t_att = att.t
    inside = (t_att >= vel.t[0] - 1e-9) & (t_att <= vel.t[-1] + 1e-9)
    rows_outside = int(np.count_nonzero(~inside))
    if not np.any(inside):
        raise TelemetryError(
            f"{path}: attitude ({att.name}, {att.t[0]:.3f}..{att.t[-1]:.3f} s) and velocity ({vel.name}, "
            f"{vel.t[0]:.3f}..{vel.t[-1]:.3f} s) do not overlap in time")
    idx = np.flatnonzero(inside)
    gap = tl.bracket_gap(vel.t, t_att[idx])
    in_gap = gap > config.max_gap
    rows_gap = int(np.count_nonzero(in_gap))
    idx = idx[~in_gap]
    if len(idx) < 2:
        raise TelemetryError(f"{path}: fewer than 2 telemetry rows where attitude and velocity overlap "
                             f"({_holds(meta)})")
    t = t_att[idx]
    rpy = att.values[idx]
    v_ned = tl.resample_linear(vel.t, vel.values, t)

    # ---- optional columns
    heading = lla = None
    hs = pick("heading")
    if hs is not None:
        if not tl.covers(hs.t, t, config.max_gap):
            notes.append(f"heading from {hs.name} covers only {hs.t[0]:.2f}..{hs.t[-1]:.2f} s: column left out")
        else:
            heading = tl.resample_angle(hs.t, hs.values[:, 0], t)      # the short way round
            used["heading"] = hs.name
    ps = pick("position")
    if ps is not None:
        lla = tl.hold_resample(ps.t, ps.values, t, config.max_gap)
        if lla is None:
            notes.append(f"position from {ps.name} covers only {ps.t[0]:.2f}..{ps.t[-1]:.2f} s: "
                         "lat,lon,alt left out")
        else:
            # the spec's units: radians unless the column name says otherwise (section 1)
            lla = np.column_stack([np.deg2rad(lla[:, 0]), np.deg2rad(lla[:, 1]), lla[:, 2]])
            used["position"] = ps.name
    rates = None
    rs = pick("rates")
    if rs is not None:
        if not tl.covers(rs.t, t, config.max_gap) or np.any(tl.bracket_gap(rs.t, t) > config.max_gap):
            notes.append(f"body rates from {rs.name} do not cover every row (gaps over {config.max_gap:g} s): "
                         "p,q,r left out")
        else:
            rates = tl.resample_linear(rs.t, rs.values, t)
            used["rates"] = rs.name
    used.setdefault("heading", None)
    used.setdefault("position", None)
    used.setdefault("rates", None)

    # ---- clock: Unix offset and camera triggers
    unix_offset = spread = None
    unix_source = None
    for name in ("SYSTEM_TIME", "GPS"):
        c = clock.get(name)
        if c is None or len(c) == 0:
            continue
        kept, _, _, _ = _select_boot(c, config, a_range)
        if len(kept):
            off = kept.values[:, 0] - kept.t
            unix_offset = float(np.median(off))
            spread = float(off.max() - off.min())
            unix_source = name if name == "SYSTEM_TIME" else "GPS week time (logging latency ~0.1 s)"
            break
    camera = None
    used["camera"] = None
    available["camera"] = {}
    for name in config.camera:
        c = clock.get(name)
        if c is None or len(c) == 0 or name not in order["camera"]:
            continue
        available["camera"][name] = len(c)
        if camera is not None:
            continue
        keep = (c.arrival > boot_bounds[0]) & (c.arrival < boot_bounds[1])
        c = c.take(np.flatnonzero(keep))
        if not len(c):
            continue
        if name in ("CAMERA_FEEDBACK", "CAMERA_TRIGGER"):
            is_unix = c.t * 1e6 >= UNIX_USEC_THRESHOLD
            if np.all(is_unix):
                t_unix = c.t
                t_cam = None if unix_offset is None else c.t - unix_offset
            else:
                t_cam = c.t
                t_unix = None if unix_offset is None else c.t + unix_offset
        else:
            t_cam = c.t
            t_unix = None if unix_offset is None else c.t + unix_offset
        camera = CameraTriggers(name, t_cam, t_unix, c.values[:, 0].astype(int))
        used["camera"] = name

    tele = Telemetry(t=t, v_ned=v_ned, rpy=rpy, heading=heading, lla=lla, source=path.name, rates_frd=rates,
                     unix_offset=unix_offset)
    gaps = [(float(t[k]), float(t[k + 1])) for k in np.flatnonzero(np.diff(t) > config.max_gap)]
    cores = {}
    if vel.name in ekf_cores:
        cores = ekf_cores[vel.name]
    report = ImportReport(
        path=str(path), kind=kind, n_bytes=path.stat().st_size, n_messages=int(meta["n_messages"]),
        used=used, available=available, counts=dict(meta["counts"]), bad_data=int(meta["bad_data"]),
        bad_bytes=int(meta["bad_bytes"]), truncated=bool(meta["truncated"]),
        bad_values={k: v for k, v in bad.items() if v}, late={k: v for k, v in late.items() if v},
        duplicates={k: v for k, v in dups.items() if v}, spikes={k: v for k, v in spikes.items() if v},
        boots=[(s.t0, s.t1, len(s.index)) for s in att_segs], boot_used=int(att_k),
        other_boots_dropped={k: v for k, v in other.items() if v},
        t_start=float(t[0]), t_end=float(t[-1]), rows=len(t), rate_hz=float(1.0 / np.median(np.diff(t))),
        max_gap=config.max_gap, gaps=gaps, rows_dropped_velocity_gap=rows_gap, rows_outside_velocity=rows_outside,
        unix_offset=unix_offset, unix_offset_source=unix_source, unix_offset_spread=spread, camera=camera,
        system=meta["system"], ekf_cores=cores, notes=tuple(notes), jumps={k: v for k, v in jumps.items() if v})
    return TelemetryImport(tele, report)


def _holds(meta) -> str:
    top = sorted(meta["counts"].items(), key=lambda kv: -kv[1])[:8]
    text = ("the log holds " + ", ".join(f"{k} x{v}" for k, v in top) + (", ..." if len(meta["counts"]) > 8 else "")
            if top else "the log holds no readable messages")
    if meta.get("bad_bytes"):
        text += f"; {meta['bad_bytes']} bytes could not be read - a damaged log?"
    return text


def sniff_kind(path) -> str:
    """``"dataflash"`` when the file starts like a DataFlash log, else ``"tlog"``."""
    with open(path, "rb") as f:
        head = f.read(2)
    return "dataflash" if head == DATAFLASH_MAGIC else "tlog"


def read_log(path, config=None) -> TelemetryImport:
    """Read a MAVLink telemetry log (.tlog) or DataFlash log (.bin) into the spec's telemetry.

    Parameters
    ----------
    path : str or Path
        The log.  Its kind is recognised from its first bytes, whatever its name.
    config : TelemetryConfig, str, Path or None
        Source priority and limits; a path is a YAML file with a ``telemetry:`` section;
        None uses the bundled ``configs/telemetry.yaml``.

    Returns
    -------
    TelemetryImport
        ``.telemetry``: :class:`fgloc.flight.Telemetry` (t (n,) s on the autopilot clock,
        strictly increasing; v_ned (n, 3) m/s; rpy (n, 3) rad; heading (n,) rad or None;
        lla (n, 3) rad, rad, m AMSL or None; source = the file name).  ``.report``: an
        :class:`~fgloc.telemetry.report.ImportReport`; ``.format()`` prints it.

    Raises
    ------
    TelemetryError
        The file is missing, empty or not a log, or has no usable attitude or velocity; the
        message names the file and what is missing.
    """
    t0 = time.perf_counter()
    path = Path(path)
    if config is None:
        config = load_telemetry_config()
    elif not isinstance(config, TelemetryConfig):
        config = load_telemetry_config(config)
    size = check_regular(path, MAX_LOG_BYTES, TelemetryError)     # a FIFO or device: refused at once
    try:
        kind = sniff_kind(path)
    except OSError as exc:
        raise TelemetryError(f"{path}: cannot read ({exc})") from None
    if size == 0:
        raise TelemetryError(f"{path}: empty file, expected a MAVLink .tlog or DataFlash .bin log")
    if kind == "dataflash":
        raw, meta = _scan_dataflash(path, config)
        streams, clock, cores = _df_streams(raw, config)
    else:
        raw, meta = _scan_tlog(path, config)
        if meta["n_messages"] == meta["bad_data"]:
            raise TelemetryError(f"{path}: no MAVLink messages found; expected a .tlog (MAVLink with "
                                 "8-byte time stamps) or a DataFlash .bin log")
        streams, clock = _tlog_streams(raw, config)
        cores = {}
    result = _assemble(path, kind, streams, clock, meta, config, cores)
    from dataclasses import replace
    return TelemetryImport(result.telemetry, replace(result.report, elapsed_s=time.perf_counter() - t0))
