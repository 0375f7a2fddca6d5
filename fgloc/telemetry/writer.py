"""Write telemetry as a MAVLink telemetry log (``.tlog``) with pymavlink's encoder.

A ``.tlog`` is what a ground station records: each MAVLink packet preceded by its 8-byte
big-endian receive time (Unix microseconds).  :func:`write_tlog` writes the messages an
ArduPilot vehicle streams - HEARTBEAT and SYSTEM_TIME at 1 Hz, ATTITUDE (or
ATTITUDE_QUATERNION), LOCAL_POSITION_NED and/or GLOBAL_POSITION_INT per telemetry row,
CAMERA_FEEDBACK per camera trigger - so a CSV flight can be turned into the log a real
vehicle would have produced, and tests can build logs covering every message and priority.

Precision: ``time_boot_ms`` is whole milliseconds; ATTITUDE and LOCAL_POSITION_NED carry
float32; GLOBAL_POSITION_INT velocity is whole cm/s (int16), lat/lon 1e-7 deg, alt mm.
"""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from fgloc.atomic import write_bytes
from fgloc.errors import TelemetryError
from fgloc.frames import euler_zyx_to_matrix, matrix_to_quat

#: tlog receive times when no Unix offset is given: 2026-01-01T00:00:00Z.
DEFAULT_EPOCH = 1767225600.0
_VELOCITY_MESSAGES = ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT")
_ATTITUDE_MESSAGES = ("ATTITUDE", "ATTITUDE_QUATERNION")


def _int_clip(x, lo, hi):
    return int(np.clip(np.round(x), lo, hi))


def write_tlog(telemetry, path, *, velocity=_VELOCITY_MESSAGES, attitude="ATTITUDE",
               unix_offset: float | None = None, camera_times=None, boot_offset: float = 0.0,
               system_id: int = 1, component_id: int = 1) -> Path:
    """Write ``telemetry`` (a :class:`fgloc.flight.Telemetry`) to ``path`` as a MAVLink 2 tlog.

    Parameters
    ----------
    telemetry : Telemetry
        t (n,) s, v_ned (n, 3) m/s, rpy (n, 3) rad; heading (n,) rad, lla (n, 3)
        (rad, rad, m AMSL, the spec's units) and rates_frd (n, 3) rad/s (ATTITUDE's
        rollspeed, pitchspeed, yawspeed; NaN when None) when present.
    path : str or Path
        Output file, written atomically.
    velocity : sequence of str
        Velocity messages to write, any of LOCAL_POSITION_NED, GLOBAL_POSITION_INT (the
        latter also carries lat/lon/alt - 0/0 meaning "no fix" when ``lla`` is None - and
        heading - 65535 "unknown" when ``heading`` is None).
    attitude : str or None
        ATTITUDE (roll, pitch, yaw) or ATTITUDE_QUATERNION, or None for none.
    unix_offset : float or None
        Seconds; when given, SYSTEM_TIME messages say ``t_unix = t_boot + unix_offset``
        and the tlog receive times use it.  None: no SYSTEM_TIME.
    camera_times : array_like (m,) or None
        Camera trigger times on the telemetry clock (s); written as CAMERA_FEEDBACK with
        ``time_usec`` in Unix time when ``unix_offset`` is given, else boot time.
    boot_offset : float
        Seconds added to every time to get ``time_boot_ms`` (boot time must be >= 0).
    system_id, component_id : int
        MAVLink source ids of the vehicle.

    Returns
    -------
    Path
    """
    from pymavlink.dialects.v20 import ardupilotmega as mav2

    velocity = tuple(velocity)
    for v in velocity:
        if v not in _VELOCITY_MESSAGES:
            raise ValueError(f"write_tlog: velocity message {v!r} is not one of {_VELOCITY_MESSAGES}")
    if attitude is not None and attitude not in _ATTITUDE_MESSAGES:
        raise ValueError(f"write_tlog: attitude message {attitude!r} is not one of {_ATTITUDE_MESSAGES}")
    t = np.asarray(telemetry.t, float) + boot_offset
    if len(t) == 0:
        raise TelemetryError(f"{telemetry.source}: no telemetry rows to write")
    if t[0] < 0 or t[-1] * 1e3 >= 2**32:
        raise TelemetryError(f"{telemetry.source}: boot times {t[0]:.3f}..{t[-1]:.3f} s do not fit MAVLink "
                             "time_boot_ms (0 .. 49 days); pass boot_offset")
    v = np.asarray(telemetry.v_ned, float)
    rpy = np.asarray(telemetry.rpy, float)
    # ATTITUDE rollspeed, pitchspeed, yawspeed: the body rates when known, else NaN (which the
    # import reads as "no rates" -- zeros would be read as a vehicle that does not rotate)
    rates = getattr(telemetry, "rates_frd", None)
    pqr = np.full((len(t), 3), np.nan) if rates is None else np.asarray(rates, float)
    ms = np.round(t * 1e3).astype(np.int64)
    if attitude == "ATTITUDE_QUATERNION":        # TUM order qx, qy, qz, qw of R_NED_FRD
        quat = matrix_to_quat(euler_zyx_to_matrix(rpy[:, 0], rpy[:, 1], rpy[:, 2]))
    # positions for LOCAL_POSITION_NED: trapezoidal integral of the velocity from the first row
    p = np.vstack([np.zeros(3), np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t)[:, None], axis=0)])

    mav = mav2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    epoch = DEFAULT_EPOCH if unix_offset is None else float(unix_offset)
    events: list[tuple[float, int, object]] = []   # (boot time, order, message)

    t_sec = np.arange(np.floor(t[0]), t[-1] + 1e-9, 1.0)
    for ts in t_sec:
        events.append((ts, 0, mav2.MAVLink_heartbeat_message(
            mav2.MAV_TYPE_QUADROTOR, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA, 81, 5, mav2.MAV_STATE_ACTIVE, 3)))
        if unix_offset is not None:
            events.append((ts, 1, mav2.MAVLink_system_time_message(
                int(round((ts + unix_offset) * 1e6)), int(round(ts * 1e3)))))
    for i in range(len(t)):
        tb = int(ms[i])
        if attitude == "ATTITUDE":
            events.append((t[i], 2, mav2.MAVLink_attitude_message(tb, rpy[i, 0], rpy[i, 1], rpy[i, 2], *pqr[i])))
        elif attitude == "ATTITUDE_QUATERNION":
            qx, qy, qz, qw = quat[i]
            events.append((t[i], 2, mav2.MAVLink_attitude_quaternion_message(
                tb, qw, qx, qy, qz, 0.0, 0.0, 0.0, [0.0, 0.0, 0.0, 0.0])))
        if "LOCAL_POSITION_NED" in velocity:
            events.append((t[i], 3, mav2.MAVLink_local_position_ned_message(tb, *p[i], *v[i])))
        if "GLOBAL_POSITION_INT" in velocity:
            if telemetry.lla is not None:
                lat, lon, alt = np.asarray(telemetry.lla, float)[i]
                lat, lon = np.rad2deg(lat), np.rad2deg(lon)          # spec: radians in fgloc
                lat_i, lon_i, alt_i = _int_clip(lat * 1e7, -9e8, 9e8), _int_clip(lon * 1e7, -18e8, 18e8), \
                    _int_clip(alt * 1e3, -2**31, 2**31 - 1)
            else:
                lat_i = lon_i = alt_i = 0
            hdg = 65535 if telemetry.heading is None else \
                _int_clip(np.rad2deg(np.mod(telemetry.heading[i], 2 * np.pi)) * 100.0, 0, 35999)
            vc = [_int_clip(x * 100.0, -32768, 32767) for x in v[i]]        # m/s -> cm/s
            events.append((t[i], 4, mav2.MAVLink_global_position_int_message(
                tb, lat_i, lon_i, alt_i, 0, vc[0], vc[1], vc[2], hdg)))
    if camera_times is not None:
        for k, tc in enumerate(np.asarray(camera_times, float) + boot_offset):
            usec = int(round(((tc + unix_offset) if unix_offset is not None else tc) * 1e6))
            events.append((tc, 5, mav2.MAVLink_camera_feedback_message(
                usec, 0, 0, k, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, k + 1)))
    events.sort(key=lambda e: (e[0], e[1]))
    out = bytearray()
    for tb, _, msg in events:
        out += struct.pack(">Q", int(round((epoch + tb) * 1e6)))
        out += msg.pack(mav)
    return write_bytes(path, bytes(out))
