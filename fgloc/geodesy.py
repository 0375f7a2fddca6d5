"""WGS-84 geodesy: latitude / longitude / height to Earth-centred (ECEF) and local
east-north-up (ENU) coordinates.  Angles in radians (the spec's units), heights and
coordinates in metres.  Only numpy."""
from __future__ import annotations

import numpy as np

WGS84_A = 6378137.0                     #: semi-major axis, m
WGS84_F = 1.0 / 298.257223563           #: flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)    #: first eccentricity squared


def lla_to_ecef(lla) -> np.ndarray:
    """(..., 3) lat, lon (rad), height above the ellipsoid (m) -> (..., 3) ECEF, m."""
    lla = np.asarray(lla, float)
    lat, lon, h = lla[..., 0], lla[..., 1], lla[..., 2]
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    return np.stack([(n + h) * np.cos(lat) * np.cos(lon), (n + h) * np.cos(lat) * np.sin(lon),
                     (n * (1.0 - WGS84_E2) + h) * np.sin(lat)], axis=-1)


def R_ENU_ECEF(lat: float, lon: float) -> np.ndarray:
    """(3, 3) rotation taking ECEF vectors into the ENU frame at (lat, lon)."""
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


def lla_to_enu(lla, origin_lla) -> np.ndarray:
    """(..., 3) lat, lon, height -> ENU metres about ``origin_lla`` (3,)."""
    origin_lla = np.asarray(origin_lla, float)
    d = lla_to_ecef(lla) - lla_to_ecef(origin_lla)
    return d @ R_ENU_ECEF(origin_lla[0], origin_lla[1]).T
