"""A reference trajectory into groundtruth.csv (spec section 2), in L on the camera clock.

Sources: an RTKLIB solution file (``.pos``: ``GPST`` or ``UTC`` time as date + time or
GPS week + seconds, latitude / longitude in degrees, ellipsoidal height, quality ``Q``:
1 fixed, 2 float, 4 DGPS, 5 single, ...), an ArduPilot DataFlash log's ``GPS`` / ``GPS2``
messages (``Status`` 6: RTK fixed, 5: RTK float; GPS week time), or poses already in L
(a TUM file ``t x y z qx qy qz qw``, a EuRoC CSV, or the groundtruth.csv layout ``t,x,y,z``
with optional ``qx,qy,qz,qw``): times on the camera clock, or Unix seconds (any time after
1973) put on it with ``time_origin_unix``.

The antenna positions are put into L with the landmark survey (L's origin in latitude /
longitude / height and O_LA: ``v_L = Rz(O_LA)^T v_ENU``, spec section 1), moved from the
antenna to the body origin with the lever arm (antenna in B, FLU, metres) and the autopilot's
attitude (``p_L = p_antenna_L - R_L_B lever_B``), and put on the camera clock with
flight.yaml's ``time_origin_unix`` (``t = t_unix - time_origin_unix``).  Rows without a fixed
solution are dropped and counted per fix type (or, with ``fixed_only=False``, kept and marked:
column ``fixed`` 0).

A reference that does not fit the flight is refused rather than written: one whose rows lie
more than :data:`MAX_DISTANCE_M` from L's origin (a wrong origin or survey), or whose times do
not overlap the flight's frames (a wrong clock or ``time_origin_unix``).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fgloc.errors import FglocError, FlightFormatError, TelemetryError
from fgloc.fileio import MAX_LOG_BYTES, MAX_TABLE_BYTES, check_regular, read_head, read_text
from fgloc.frames import R_L_B_from_autopilot, rot_z
from fgloc.geodesy import lla_to_enu

GPS_EPOCH_UNIX = 315964800.0         #: 1980-01-06 00:00:00 UTC
RTK_FIXED_STATUS = 6                 #: ArduPilot GPS Status / MAVLink fix_type of an RTK fixed solution
RTKLIB_FIXED_Q = 1
#: ArduPilot's GPS ``Status`` (AP_GPS::GPS_Status, as MAVLink GPS_FIX_TYPE up to 6).
DATAFLASH_FIX_TYPES = {0: "no GPS", 1: "no fix", 2: "2D fix", 3: "3D fix", 4: "DGPS", 5: "RTK float",
                       6: "RTK fixed", 7: "static", 8: "PPP"}
#: RTKLIB's solution quality ``Q``.
RTKLIB_FIX_TYPES = {1: "fix", 2: "float", 3: "SBAS", 4: "DGPS", 5: "single", 6: "PPP"}
#: A reference row further than this from L's origin means the origin does not fit the data
#: (a flight over printed landmarks spans tens of metres).
MAX_DISTANCE_M = 1000.0
#: Times above this (1973 in Unix seconds) in a pose file are Unix times, not the camera clock.
UNIX_TIME_MIN = 1e8


@dataclass(frozen=True)
class RtkTrack:
    """Antenna fixes: ``t_unix`` (n,) UTC seconds, ``lla`` (n, 3) lat, lon (rad), height (m),
    ``fixed`` (n,) bool, ``quality`` (n,) the source's own code, ``source`` a name."""

    t_unix: np.ndarray
    lla: np.ndarray
    fixed: np.ndarray
    quality: np.ndarray
    source: str
    fix_types: dict = None                #: the source's names of its quality codes

    def fix_counts(self, rows=None) -> str:
        """How many rows (all, or the boolean ``rows``) have each quality code, by name:
        ``"300 no fix (1), 41 3D fix (3)"``."""
        q = self.quality if rows is None else self.quality[rows]
        names = self.fix_types or {}
        codes, counts = np.unique(q, return_counts=True)
        return ", ".join(f"{n} {names.get(int(c), 'code')} ({int(c)})" for c, n in zip(codes, counts))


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
    return RtkTrack(np.asarray(t), np.asarray(lla), q == RTKLIB_FIXED_Q, q, path.name, RTKLIB_FIX_TYPES)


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
        instance = max(rows, key=lambda k: (sum(r[4] == RTK_FIXED_STATUS for r in rows[k]), len(rows[k])))
    if instance not in rows:
        raise TelemetryError(f"{path}: no GPS instance {instance} (the log has {sorted(rows)})")
    a = np.asarray(rows[instance], float)
    keep = np.r_[True, np.diff(a[:, 0]) > 0]            # one row per fix (repeats are dropped)
    a = a[keep]
    lla = np.column_stack([np.radians(a[:, 1]), np.radians(a[:, 2]), a[:, 3]])
    st = a[:, 4].astype(int)
    return RtkTrack(a[:, 0], lla, st == RTK_FIXED_STATUS, st, f"{path.name} GPS{'' if instance == 0 else instance + 1}",
                    DATAFLASH_FIX_TYPES)


@dataclass(frozen=True)
class Reference:
    """``t`` (n,) camera clock, ``p_L`` (n, 3) body origin in L, ``fixed`` (n,) bool,
    ``quality`` (n,), and notes."""

    t: np.ndarray
    p_L: np.ndarray
    fixed: np.ndarray
    quality: np.ndarray
    notes: tuple[str, ...]
    q_L_B: np.ndarray | None = None     #: (n, 4) qx, qy, qz, qw of a pose reference; None for an RTK track
    rtk: bool = True                    #: an RTK track (fixed / quality columns) or poses in L


def reference_in_L(track: RtkTrack, origin_lla, o_la: float, time_origin_unix: float, lever_arm_B=None,
                   telemetry=None, time_offset: float = 0.0, fixed_only: bool = True) -> Reference:
    """The antenna track as the body origin in L on the camera clock (module docstring).
    Rows without an RTK fixed solution are dropped (``fixed_only``) and counted per fix type
    in the notes; FglocError when none is left."""
    notes = []
    t = np.asarray(track.t_unix, float) - float(time_origin_unix)
    keep = np.ones(len(t), bool)
    unfixed = ~np.asarray(track.fixed, bool)
    if unfixed.any():
        how = track.fix_counts(unfixed)
        if fixed_only:
            if unfixed.all():
                raise FglocError(f"{track.source}: no RTK fixed solution among its {len(t)} rows ({how})")
            notes.append(f"dropped {int(unfixed.sum())} of {len(t)} rows without an RTK fixed solution: {how}")
            keep &= ~unfixed
        else:
            notes.append(f"{int(unfixed.sum())} of {len(t)} rows without an RTK fixed solution kept, "
                         f"marked fixed = 0: {how}")
    lla = np.where(keep[:, None], track.lla, np.asarray(origin_lla, float)[None, :])  # dropped rows: never used
    enu = lla_to_enu(lla, np.asarray(origin_lla, float))
    p = enu @ rot_z(o_la)                                   # rows: v_L = Rz(O_LA)^T v_ENU (spec section 1)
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
    return Reference(t[keep], p[keep], track.fixed[keep], track.quality[keep], tuple(notes))


def read_pose_reference(path, time_origin_unix: float | None, lever_arm_B=None) -> Reference:
    """Poses already in L (TUM, EuRoC CSV, or groundtruth.csv's layout: module docstring) as
    a :class:`Reference`; Unix times put on the camera clock with ``time_origin_unix``; the
    lever arm (in B, FLU) moved with the file's own orientation (``p_body = p - R_L_B lever``)."""
    from fgloc.evaluation.trajectory_files import read_poses
    from fgloc.frames import matrix_to_quat

    path = Path(path)
    poses = read_poses(path)
    t, p = np.asarray(poses.t, float), np.asarray(poses.p, float)
    notes = [f"poses read as {poses.format} (positions taken as the body origin in L)"]
    if len(t) and t[0] > UNIX_TIME_MIN:
        if time_origin_unix is None:
            raise FglocError(f"{path}: its times are Unix seconds and flight.yaml has no time_origin_unix to put "
                             "them on the camera clock")
        t = t - float(time_origin_unix)
        notes.append("times are Unix seconds: put on the camera clock with flight.yaml time_origin_unix")
    first = np.r_[True, np.diff(t) > 0]                      # one pose per time stamp (repeats dropped)
    if not first.all():
        notes.append(f"{int((~first).sum())} repeated time stamps dropped")
    t, p = t[first], p[first]
    R = None if poses.R is None else np.asarray(poses.R, float)[first]
    lever = None if lever_arm_B is None else np.asarray(lever_arm_B, float)
    if lever is not None and np.any(lever != 0):
        if R is None:
            raise FglocError(f"{path}: a lever arm needs the reference's orientation, and the file has none")
        p = p - R @ lever                                    # p_body = p_antenna - R_L_B lever_B
    q = None if R is None else matrix_to_quat(R)
    n = len(t)
    return Reference(t, p, np.ones(n, bool), np.zeros(n, int), tuple(notes), q, rtk=False)


def check_fits_flight(ref: Reference, source: str, frames_t=None) -> list[str]:
    """FglocError when the reference cannot describe the flight: its median row further
    than :data:`MAX_DISTANCE_M` from L's origin, or its times not overlapping the frames
    ``frames_t`` (camera clock, when known).  Returns notes (a partial overlap)."""
    d = float(np.median(np.linalg.norm(ref.p_L, axis=1)))
    if not d <= MAX_DISTANCE_M:
        raise FglocError(f"{source}: the reference lies {_distance(d)} from L's origin (median row): the origin "
                         "(--origin / --survey) does not fit the data")
    notes = []
    if frames_t is not None and len(frames_t):
        f0, f1 = float(np.min(frames_t)), float(np.max(frames_t))
        r0, r1 = float(ref.t[0]), float(ref.t[-1])
        if r1 < f0 or r0 > f1:
            gap = f0 - r1 if r1 < f0 else r0 - f1
            raise FglocError(f"{source}: the reference spans t = {r0:.3f}..{r1:.3f} s on the camera clock, "
                             f"{_duration(gap)} {'before' if r1 < f0 else 'after'} the flight's frames "
                             f"({f0:.3f}..{f1:.3f} s): no overlap (check the reference's clock and flight.yaml "
                             "time_origin_unix)")
        inside = (ref.t >= f0) & (ref.t <= f1)
        if not inside.all():
            notes.append(f"{int((~inside).sum())} of {len(ref.t)} rows lie outside the frames' span "
                         f"{f0:.3f}..{f1:.3f} s")
    return notes


def _distance(d: float) -> str:
    return f"{d / 1000:.1f} km" if d >= 1000 else f"{d:.0f} m"


def _duration(s: float) -> str:
    for unit, size in (("years", 365.25 * 86400), ("days", 86400), ("hours", 3600), ("minutes", 60)):
        if s >= size:
            return f"{s / size:.1f} {unit}"
    return f"{s:.1f} s"


def write_reference(ref: Reference, path) -> Path:
    """groundtruth.csv (``t,x,y,z,fixed,quality``; the spec's reader takes the extra columns;
    a pose reference: ``t,x,y,z`` and its ``qx,qy,qz,qw`` when it has them), written only when
    the flight's own reader accepts it (positions, times in range)."""
    from fgloc.flight.files import _write_checked, read_groundtruth

    if not ref.rtk:
        from fgloc.flight import GroundTruth, write_groundtruth
        return write_groundtruth(GroundTruth(ref.t, ref.p_L, ref.q_L_B), path)
    if not np.all(np.isfinite(ref.t)) or not np.all(np.isfinite(ref.p_L)):
        raise ValueError("reference: non-finite values")
    lines = ["t,x,y,z,fixed,quality"]
    for t, p, f, q in zip(ref.t.tolist(), ref.p_L.tolist(), ref.fixed.tolist(), ref.quality.tolist()):
        lines.append(f"{t!r},{p[0]!r},{p[1]!r},{p[2]!r},{int(f)},{int(q)}")
    return _write_checked(path, "\n".join(lines) + "\n", read_groundtruth)


def _is_rtklib(path: Path) -> bool:
    """An RTKLIB solution: a ``.pos`` file, or text whose first line is a ``%`` header."""
    if path.suffix.lower() == ".pos":
        return True
    with open(path, "rb") as f:
        head = f.read(4096).lstrip()
    return head.startswith(b"%")


def _flight_frame_times(flight_dir: Path, meta):
    """The camera-clock times of the flight's frames (frames.csv, else detections.csv), or None."""
    from fgloc.flight import read_detections, read_frames
    from fgloc.flight.folder import flight_paths

    paths = flight_paths(flight_dir, meta)
    if paths["frames"].exists():
        return read_frames(paths["frames"]).t
    if paths["detections"].exists():
        return read_detections(paths["detections"]).t
    return None


def import_reference(src, flight_dir, origin_lla=None, o_la=None, survey=None, lever_arm_B=None,
                     gps_instance: int | None = None, fixed_only: bool = True, out=None):
    """``src`` (RTKLIB .pos, a DataFlash .bin, or poses in L: TUM / EuRoC / groundtruth.csv
    layout) -> ``flight_dir/groundtruth.csv`` (or ``out``).

    For an RTK track the L frame comes from ``survey`` (a lat/lon landmark survey,
    :func:`fgloc.survey.survey_map`) or from ``origin_lla`` (lat, lon rad, height m) and
    ``o_la`` (rad); rows without an RTK fixed solution are dropped (``fixed_only``) and counted
    per fix type.  Refused (FglocError) when the reference does not fit the flight
    (:func:`check_fits_flight`).  Returns ``(path, Reference)``."""
    from fgloc.flight import FlightMeta, read_flight, read_flight_meta

    src, flight_dir = Path(src), Path(flight_dir)
    if not src.is_file():
        raise FglocError(f"{src}: file not found")
    if not flight_dir.is_dir():
        raise FglocError(f"{flight_dir}: not a flight folder (no such folder)")
    meta_path = flight_dir / "flight.yaml"
    meta = read_flight_meta(meta_path) if meta_path.exists() else None
    binary = read_head(src, 2, FglocError) == b"\xa3\x95"
    if not binary and src.suffix.lower() == ".tlog":
        raise FglocError(f"{src}: a MAVLink telemetry log holds no RTK track to read here (give an RTKLIB .pos, "
                         "a DataFlash .bin, or poses in L as TUM / CSV)")
    if not binary and not _is_rtklib(src):                 # poses already in L
        if survey is not None or origin_lla is not None or o_la is not None:
            given = f"--survey {survey}" if survey is not None else "--origin / --o-la"
            raise FglocError(f"{src}: holds poses already in L (TUM, EuRoC or groundtruth.csv layout); {given} "
                             "places an RTK track in L and is not used for it: leave it out")
        ref = read_pose_reference(src, None if meta is None else meta.time_origin_unix, lever_arm_B)
        notes = check_fits_flight(ref, str(src), _flight_frame_times(flight_dir, meta or FlightMeta()))
        ref = replace(ref, notes=ref.notes + tuple(notes))
        return write_reference(ref, out or flight_dir / "groundtruth.csv"), ref
    if survey is not None:
        from fgloc.survey import survey_map
        sm = survey_map(survey)
        if sm.origin_lla is None:
            raise FglocError(f"{survey}: a survey in latitude/longitude is needed to put an RTK track into L")
        origin_lla, o_la = sm.origin_lla, sm.o_la
    if origin_lla is None or o_la is None:
        raise FglocError("the RTK track needs L's origin and O_LA: give --survey FILE (lat/lon) or --origin and --o-la")
    if meta is None or meta.time_origin_unix is None:
        raise FglocError(f"{meta_path}: no time_origin_unix, so the RTK times cannot be put on the camera clock "
                         "(import the images with EXIF or trigger times first)")
    track = read_log_gps(src, gps_instance) if binary else read_rtklib_pos(src)
    ref = reference_in_L(track, origin_lla, o_la, meta.time_origin_unix, None, None, meta.time_offset, fixed_only)
    notes = check_fits_flight(ref, track.source, _flight_frame_times(flight_dir, meta))   # before the lever arm
    if lever_arm_B is not None and np.any(np.asarray(lever_arm_B, float) != 0):
        telemetry = read_flight(flight_dir).telemetry
        ref = reference_in_L(track, origin_lla, o_la, meta.time_origin_unix, lever_arm_B, telemetry,
                             meta.time_offset, fixed_only)
    ref = replace(ref, notes=ref.notes + tuple(notes))
    path = write_reference(ref, out or flight_dir / "groundtruth.csv")
    return path, ref

