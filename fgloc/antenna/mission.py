"""Mission files the autopilot's ground station loads (QGC WPL 110, read and written with
pymavlink's ``mavwp.MAVWPLoader``), their waypoints in WGS-84 from the site's origin
(landmarks.yaml ``origin_lla`` and ``o_la``, spec v3) and back to L.

Layout of the missions written here: item 0 is home at L's origin (``MAV_FRAME_GLOBAL``,
its height), then ``MAV_CMD_DO_CHANGE_SPEED`` items where the speed changes and
``MAV_CMD_NAV_WAYPOINT`` items (``MAV_FRAME_GLOBAL_RELATIVE_ALT``: height above home, i.e.
Z_L; param1 the hold time, s).  Read back, a waypoint in ``MAV_FRAME_GLOBAL`` gives
``z = alt - origin height``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgloc.atomic import atomic_path
from fgloc.errors import FglocError
from fgloc.frames import rot_z
from fgloc.geodesy import lla_to_enu

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3


@dataclass(frozen=True)
class Mission:
    """Waypoints in L: ``points_L`` (n, 3), ``hold`` (n,) s at each, ``speed`` (n,) m/s of
    the leg that ends at each (the first: unused)."""

    points_L: np.ndarray
    hold: np.ndarray
    speed: np.ndarray


def site_origin(landmarks, where: str = "landmarks.yaml"):
    """(origin_lla (3,) radians, radians, metres; o_la) of a LandmarkMap, or a FglocError
    saying what is missing (spec v3: written by ``fgloc landmarks layout --survey``)."""
    missing = [k for k in ("origin_lla", "o_la") if getattr(landmarks, k, None) is None]
    if missing:
        raise FglocError(f"{where}: no {' and no '.join(missing)}: a mission in WGS-84 needs the site's origin "
                         "and O_LA (spec v3; `fgloc landmarks layout --survey` writes them from a GNSS survey)")
    lat, lon, h = (float(v) for v in landmarks.origin_lla)
    return np.array([math.radians(lat), math.radians(lon), h]), float(landmarks.o_la)


def l_to_lla(p_L, origin_lla, o_la: float) -> np.ndarray:
    """(n, 3) lat, lon (radians), height of points in L (``v_ENU = Rz(O_LA) v_L``), by
    Newton steps on :func:`fgloc.geodesy.lla_to_enu` (exact to far below a millimetre)."""
    enu = np.atleast_2d(np.asarray(p_L, float)) @ rot_z(o_la).T
    origin = np.asarray(origin_lla, float)
    a = 6378137.0
    lla = np.empty_like(enu)
    lla[:, 0] = origin[0] + enu[:, 1] / a
    lla[:, 1] = origin[1] + enu[:, 0] / (a * math.cos(origin[0]))
    lla[:, 2] = origin[2] + enu[:, 2]
    eps = 1e-7
    for _ in range(4):
        r = lla_to_enu(lla, origin) - enu
        J = np.stack([(lla_to_enu(lla + eps * np.eye(3)[i], origin) - lla_to_enu(lla - eps * np.eye(3)[i], origin))
                      / (2 * eps) for i in range(3)], axis=-1)
        lla = lla - np.linalg.solve(J, r[..., None])[..., 0]
    return lla


def lla_to_l(lla, origin_lla, o_la: float) -> np.ndarray:
    """(n, 3) points in L of lat, lon (radians), height."""
    return lla_to_enu(np.atleast_2d(np.asarray(lla, float)), np.asarray(origin_lla, float)) @ rot_z(o_la)


def write_mission(path, mission: Mission, origin_lla, o_la: float) -> Path:
    """Write ``mission`` as QGC WPL 110 with ``mavwp.MAVWPLoader.save`` (atomically)."""
    from pymavlink import mavutil, mavwp

    lla = l_to_lla(mission.points_L, origin_lla, o_la)
    loader = mavwp.MAVWPLoader()
    mk = mavutil.mavlink.MAVLink_mission_item_message

    def add(frame, command, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0.0, y=0.0, z=0.0):
        loader.add(mk(0, 0, loader.count(), frame, command, 0, 1, p1, p2, p3, p4, x, y, z))

    add(MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, x=math.degrees(origin_lla[0]), y=math.degrees(origin_lla[1]),
        z=float(origin_lla[2]))
    speed = None
    for i, (p, h, v) in enumerate(zip(lla, mission.hold, mission.speed)):
        if i > 0 and v != speed:
            add(MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_CMD_DO_CHANGE_SPEED, p1=1.0, p2=float(v), p3=-1.0)
            speed = v
        add(MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_CMD_NAV_WAYPOINT, p1=float(h),
            x=math.degrees(p[0]), y=math.degrees(p[1]), z=float(mission.points_L[i][2]))
    path = Path(path)
    with atomic_path(path) as tmp:
        loader.save(str(tmp))
    return path


def read_mission(path, origin_lla, o_la: float, default_speed: float = 1.0) -> Mission:
    """The navigation waypoints of a QGC WPL mission (``mavwp.MAVWPLoader.load``) in L: home
    (item 0) skipped, ``NAV_WAYPOINT`` / ``NAV_TAKEOFF`` items kept (hold time from param1),
    ``DO_CHANGE_SPEED`` setting the speed of the legs after it (``default_speed`` m/s before)."""
    from pymavlink import mavwp

    path = Path(path)
    loader = mavwp.MAVWPLoader()
    try:
        loader.load(str(path))
    except (OSError, ValueError, mavwp.MAVWPError) as exc:
        raise FglocError(f"{path}: not a QGC WPL mission ({str(exc).strip() or type(exc).__name__})") from None
    pts, hold, speed = [], [], []
    v = float(default_speed)
    origin = np.asarray(origin_lla, float)
    for i in range(1, loader.count()):
        w = loader.wp(i)
        if w.command == MAV_CMD_DO_CHANGE_SPEED:
            if not (math.isfinite(w.param2) and w.param2 > 0):
                raise FglocError(f"{path}: item {i}: DO_CHANGE_SPEED to {w.param2!r} m/s")
            v = float(w.param2)
            continue
        if w.command not in (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_TAKEOFF):
            continue
        if w.frame not in (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT):
            raise FglocError(f"{path}: item {i}: frame {w.frame} (expected 0 global or 3 relative altitude)")
        vals = (w.x, w.y, w.z, w.param1)
        if not all(math.isfinite(x) for x in vals) or abs(w.x) > 90 or abs(w.y) > 180:
            raise FglocError(f"{path}: item {i}: lat {w.x!r}, lon {w.y!r}, alt {w.z!r} is not a position")
        z = w.z if w.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT else w.z - origin[2]
        p = lla_to_l(np.array([math.radians(w.x), math.radians(w.y), origin[2]]), origin, o_la)[0]
        pts.append([p[0], p[1], z])
        hold.append(max(0.0, float(w.param1)))
        speed.append(v)
    if len(pts) < 2:
        raise FglocError(f"{path}: {len(pts)} navigation waypoint(s) after home; a mission needs two")
    return Mission(points_L=np.array(pts, float), hold=np.array(hold), speed=np.array(speed))
