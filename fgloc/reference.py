"""An RTK reference trajectory into groundtruth.csv (spec section 2), in L on the camera clock.

Sources: an RTKLIB solution file (``.pos``: ``GPST`` or ``UTC`` time as date + time or
GPS week + seconds, latitude / longitude in degrees, ellipsoidal height, quality ``Q``:
1 fixed, 2 float, 4 DGPS, 5 single, ...) or an ArduPilot DataFlash log's ``GPS`` / ``GPS2``
messages (``Status`` 6: RTK fixed, 5: RTK float; GPS week time).

The antenna positions are put into L with the landmark survey (L's origin in latitude /
longitude / height and O_LA: ``v_L = Rz(O_LA)^T v_ENU``, spec section 1), moved from the
antenna to the body origin with the lever arm (antenna in B, FLU, metres) and the autopilot's
attitude (``p_L = p_antenna_L - R_L_B lever_B``), and put on the camera clock with
flight.yaml's ``time_origin_unix`` (``t = t_unix - time_origin_unix``).  Rows without a fixed
solution are kept and marked (column ``fixed`` 0), or dropped with ``fixed_only``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgloc.errors import FglocError, FlightFormatError, TelemetryError
from fgloc.fileio import MAX_LOG_BYTES, MAX_TABLE_BYTES, check_regular, read_head, read_text
from fgloc.frames import R_L_B_from_autopilot, rot_z
from fgloc.geodesy import lla_to_enu

GPS_EPOCH_UNIX = 315964800.0         #: 1980-01-06 00:00:00 UTC
RTK_FIXED_STATUS = 6                 #: ArduPilot GPS Status / MAVLink fix_type of an RTK fixed solution
RTKLIB_FIXED_Q = 1


@dataclass(frozen=True)
class RtkTrack:
    """Antenna fixes: ``t_unix`` (n,) UTC seconds, ``lla`` (n, 3) lat, lon (rad), height (m),
    ``fixed`` (n,) bool, ``quality`` (n,) the source's own code, ``source`` a name."""

    t_unix: np.ndarray
    lla: np.ndarray
    fixed: np.ndarray
    quality: np.ndarray
    source: str


def _leap_seconds() -> float:
    from fgloc.telemetry import load_telemetry_config
    return float(load_telemetry_config().gps_leap_seconds)


def read_rtklib_pos(path, leap_seconds: float | None = None) -> RtkTrack:
    """An RTKLIB ``.pos`` solution (lat/lon/height output) -> :class:`RtkTrack`."""
    import calendar

    path = Path(path)
    lines = read_text(path, MAX_TABLE_BYTES, FlightFormatError).splitlines()
    leap = _leap_seconds() if leap_seconds is None else float(leap_seconds)
    system = None
    t, lla, q = [], [], []
    for n, line in enumerate(lines, 1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("%"):
            if "latitude" in s or "x-ecef" in s:
                if "x-ecef" in s or "e-baseline" in s:
                    raise FlightFormatError(f"{path}:{n}: RTKLIB output in ECEF / ENU; export latitude/longitude/height")
                system = "UTC" if "UTC" in s else ("JST" if "JST" in s else "GPST")
            continue
        tok = s.split()
        if len(tok) < 6:
            raise FlightFormatError(f"{path}:{n}: expected time, latitude, longitude, height, Q, ns")
        try:
            if "/" in tok[0]:
                y, mo, d = (int(v) for v in tok[0].split("/"))
                hh, mm, ss = tok[1].split(":")
                sec = calendar.timegm((y, mo, d, int(hh), int(mm), 0, 0, 0, 0)) + float(ss)
            else:
                sec = GPS_EPOCH_UNIX + int(tok[0]) * 604800.0 + float(tok[1])
            lat, lon, h, quality = float(tok[2]), float(tok[3]), float(tok[4]), int(tok[5])
        except ValueError:
            raise FlightFormatError(f"{path}:{n}: cannot read {s[:60]!r} (latitude/longitude in degrees expected)") from None
        if abs(lat) > 90 or abs(lon) > 180 or not np.isfinite([lat, lon, h]).all():
            raise FlightFormatError(f"{path}:{n}: latitude/longitude out of range")
        if system in (None, "GPST"):
            sec -= leap
        elif system == "JST":
            sec -= 9 * 3600.0
        if t and sec <= t[-1]:
            raise FlightFormatError(f"{path}:{n}: time does not increase")
        t.append(sec)
        lla.append((np.radians(lat), np.radians(lon), h))
        q.append(quality)
    if not t:
        raise FlightFormatError(f"{path}: no solutions in the file")
    q = np.asarray(q, int)
    return RtkTrack(np.asarray(t), np.asarray(lla), q == RTKLIB_FIXED_Q, q, path.name)


def read_log_gps(path, instance: int | None = None, leap_seconds: float | None = None) -> RtkTrack:
    """The GPS / GPS2 fixes of an ArduPilot DataFlash log -> :class:`RtkTrack`.

    ``instance`` 0 (GPS) or 1 (GPS2); None: the receiver with the most RTK-fixed rows.
    ``Alt`` is above mean sea level (the survey's heights must be too)."""
    from pymavlink import DFReader

    path = Path(path)
    check_regular(path, MAX_LOG_BYTES, TelemetryError)
    if read_head(path, 2, TelemetryError) != b"\xa3\x95":
        raise TelemetryError(f"{path}: not a DataFlash log (GPS references are read from .bin logs)")
    leap = _leap_seconds() if leap_seconds is None else float(leap_seconds)
    rows: dict[int, list] = {}
    try:
        log = DFReader.DFReader_binary(str(path), zero_time_base=True)
        while True:
            m = log.recv_match(type=["GPS", "GPS2"])
            if m is None:
                break
            d = m.to_dict()
            inst = int(d.get("I", 1 if m.get_type() == "GPS2" else 0))
            week, ms = d.get("GWk"), d.get("GMS")
            if not week or ms is None:
                continue
            rows.setdefault(inst, []).append((GPS_EPOCH_UNIX + week * 604800.0 + ms * 1e-3 - leap,
                                              d["Lat"], d["Lng"], d["Alt"], int(d["Status"])))
    except (OSError, ValueError, KeyError, IndexError) as exc:
        raise TelemetryError(f"{path}: cannot read the GPS messages ({exc})") from None
    if not rows:
        raise TelemetryError(f"{path}: no GPS or GPS2 messages with GPS week time")
    if instance is None:
        instance = max(rows, key=lambda k: (sum(r[4] >= RTK_FIXED_STATUS for r in rows[k]), len(rows[k])))
    if instance not in rows:
        raise TelemetryError(f"{path}: no GPS instance {instance} (the log has {sorted(rows)})")
    a = np.asarray(rows[instance], float)
    keep = np.r_[True, np.diff(a[:, 0]) > 0]            # one row per fix (repeats are dropped)
    a = a[keep]
    lla = np.column_stack([np.radians(a[:, 1]), np.radians(a[:, 2]), a[:, 3]])
    st = a[:, 4].astype(int)
    return RtkTrack(a[:, 0], lla, st >= RTK_FIXED_STATUS, st, f"{path.name} GPS{'' if instance == 0 else instance + 1}")


@dataclass(frozen=True)
class Reference:
    """``t`` (n,) camera clock, ``p_L`` (n, 3) body origin in L, ``fixed`` (n,) bool,
    ``quality`` (n,), and notes."""

    t: np.ndarray
    p_L: np.ndarray
    fixed: np.ndarray
    quality: np.ndarray
    notes: tuple[str, ...]


def reference_in_L(track: RtkTrack, origin_lla, o_la: float, time_origin_unix: float, lever_arm_B=None,
                   telemetry=None, time_offset: float = 0.0, fixed_only: bool = False) -> Reference:
    """The antenna track as the body origin in L on the camera clock (module docstring)."""
    notes = []
    t = np.asarray(track.t_unix, float) - float(time_origin_unix)
    enu = lla_to_enu(track.lla, np.asarray(origin_lla, float))
    p = enu @ rot_z(o_la)                                   # rows: v_L = Rz(O_LA)^T v_ENU (spec section 1)
    keep = np.ones(len(t), bool)
    if fixed_only:
        keep &= track.fixed
    lever = None if lever_arm_B is None else np.asarray(lever_arm_B, float)
    if lever is not None and np.any(lever != 0):
        if telemetry is None:
            raise FglocError("a lever arm needs the flight's telemetry (attitude)")
        from fgloc.align import telemetry_at
        t_tel = t + time_offset
        inside = (t_tel >= telemetry.t[0]) & (t_tel <= telemetry.t[-1])
        if (~inside & keep).any():
            notes.append(f"{int((~inside & keep).sum())} reference rows outside the telemetry's span dropped "
                         "(no attitude for the lever arm)")
        keep &= inside
        if not keep.any():
            raise FglocError(f"{track.source}: no reference time lies inside the telemetry's span "
                             "(check time_origin_unix and time_offset in flight.yaml)")
        s = telemetry_at(telemetry, t[keep], time_offset)
        R = R_L_B_from_autopilot(s.rpy[:, 0], s.rpy[:, 1], s.rpy[:, 2], o_la)
        p = p.copy()
        p[keep] = p[keep] - R @ lever                       # p_body = p_antenna - R_L_B lever_B
    if not keep.any():
        raise FglocError(f"{track.source}: no fixed solution in the track")
    n_float = int((~track.fixed[keep]).sum())
    if n_float:
        notes.append(f"{n_float} of {int(keep.sum())} rows without an RTK fixed solution (marked fixed = 0)")
    return Reference(t[keep], p[keep], track.fixed[keep], track.quality[keep], tuple(notes))


def write_reference(ref: Reference, path) -> Path:
    """groundtruth.csv (``t,x,y,z,fixed,quality``; the spec's reader takes the extra columns),
    written only when the flight's own reader accepts it (positions, times in range)."""
    from fgloc.flight.files import _write_checked, read_groundtruth

    if not np.all(np.isfinite(ref.t)) or not np.all(np.isfinite(ref.p_L)):
        raise ValueError("reference: non-finite values")
    lines = ["t,x,y,z,fixed,quality"]
    for t, p, f, q in zip(ref.t.tolist(), ref.p_L.tolist(), ref.fixed.tolist(), ref.quality.tolist()):
        lines.append(f"{t!r},{p[0]!r},{p[1]!r},{p[2]!r},{int(f)},{int(q)}")
    return _write_checked(path, "\n".join(lines) + "\n", read_groundtruth)


def _check_overlap(ref: Reference, flight_dir: Path, source) -> None:
    """The reference must share time with the flight's camera frames (else it is of another
    flight, or time_origin_unix is wrong)."""
    from fgloc.flight import read_detections, read_frames
    from fgloc.flight.folder import flight_meta, flight_paths

    paths = flight_paths(flight_dir, flight_meta(flight_dir))
    t = (read_frames(paths["frames"]).t if paths["frames"].exists() else
         read_detections(paths["detections"]).t if paths["detections"].exists() else None)
    if t is None or not len(t) or not len(ref.t):
        return
    if ref.t[-1] < t[0] or ref.t[0] > t[-1]:
        raise FglocError(f"{source}: the reference spans [{ref.t[0]:.6g}, {ref.t[-1]:.6g}] s on the camera clock, the "
                         f"flight's frames [{t[0]:.6g}, {t[-1]:.6g}] s: no overlap (another flight's log, or "
                         "flight.yaml time_origin_unix wrong?)")


def import_reference(src, flight_dir, origin_lla=None, o_la=None, survey=None, lever_arm_B=None,
                     gps_instance: int | None = None, fixed_only: bool = False, out=None):
    """``src`` (RTKLIB .pos or a DataFlash .bin) -> ``flight_dir/groundtruth.csv`` (or ``out``).

    The L frame comes from ``survey`` (a lat/lon landmark survey, :func:`fgloc.survey.survey_map`)
    or from ``origin_lla`` (lat, lon rad, height m) and ``o_la`` (rad).  Returns
    ``(path, Reference)``."""
    from fgloc.flight import read_flight, read_flight_meta

    src, flight_dir = Path(src), Path(flight_dir)
    if survey is not None:
        from fgloc.survey import survey_map
        sm = survey_map(survey)
        if sm.origin_lla is None:
            raise FglocError(f"{survey}: a survey in latitude/longitude is needed to put an RTK track into L")
        origin_lla, o_la = sm.origin_lla, sm.o_la
    if origin_lla is None or o_la is None:
        raise FglocError("the RTK track needs L's origin and O_LA: give --survey FILE (lat/lon) or --origin and --o-la")
    meta_path = flight_dir / "flight.yaml"
    meta = read_flight_meta(meta_path) if meta_path.exists() else None
    if meta is None or meta.time_origin_unix is None:
        raise FglocError(f"{meta_path}: no time_origin_unix, so the RTK times cannot be put on the camera clock "
                         "(import the images with EXIF or trigger times first)")
    binary = read_head(src, 2, FglocError) == b"\xa3\x95"
    track = read_log_gps(src, gps_instance) if binary else read_rtklib_pos(src)
    telemetry = None
    if lever_arm_B is not None and np.any(np.asarray(lever_arm_B, float) != 0):
        telemetry = read_flight(flight_dir).telemetry
    ref = reference_in_L(track, origin_lla, o_la, meta.time_origin_unix, lever_arm_B, telemetry,
                         meta.time_offset, fixed_only)
    _check_overlap(ref, Path(flight_dir), src)
    path = write_reference(ref, out or flight_dir / "groundtruth.csv")
    return path, ref

