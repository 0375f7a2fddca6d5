"""Landmark maps (landmarks.yaml, spec section 2) from a pattern or from a survey.

- :func:`thesis_map`: the thesis layout (its Figure 7.1, spec section 3).
- :func:`grid_map`: N x M landmarks at a spacing, rows along Y_L.
- :func:`survey_map`: from surveyed points, two per sheet — inner corner 0 and one more inner
  corner k (spec section 3 numbering; e.g. 2 at the end of the bottom row) — in local metres
  or latitude / longitude / height.  Corner 0 gives the position, the direction to corner k
  the yaw.  L has its origin at corner 0 of the lowest id; from lat/lon (or a local frame
  declared east-north-up) L's axes are that landmark's own, so its yaw is 0 and the survey
  gives the landmark alignment angle O_LA: the bearing of its y axis, counter-clockwise from
  north (spec section 1: ``v_ENU = Rz(O_LA) v_L``).

Survey file: CSV with header ``id,corner,x,y,z`` (metres) or ``id,corner,lat,lon,alt``
(degrees, metres), one row per surveyed point.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgloc.errors import FlightFormatError
from fgloc.fileio import MAX_TABLE_BYTES, read_text
from fgloc.flightdata import Landmark, LandmarkMap
from fgloc.frames import rot_z, wrap_angle
from fgloc.geodesy import lla_to_enu
from fgloc.sim.layouts import grid_positions, staggered_positions

SQUARE_SIZE = 0.07
SQUARES = (4, 5)
ID_BITS = 4
#: A surveyed corner-to-corner distance further than this from the board's is reported, m.
SURVEY_CHECK_TOL = 0.01


def _map(positions, yaws=None, square_size=SQUARE_SIZE, placement_sigma=None, ids=None) -> LandmarkMap:
    positions = np.asarray(positions, float).reshape(-1, 3)
    ids = range(len(positions)) if ids is None else ids
    yaws = np.zeros(len(positions)) if yaws is None else yaws
    return LandmarkMap(square_size=float(square_size), squares=SQUARES, id_bits=ID_BITS,
                       landmarks=tuple(Landmark(int(i), p.copy(), float(y)) for i, p, y in zip(ids, positions, yaws)),
                       placement_sigma=placement_sigma)


def thesis_map(n: int = 15, spacing: float = 1.0, lateral_offset: float = 1.0) -> LandmarkMap:
    """The thesis layout: id 2k at (0, k spacing, 0), id 2k+1 at (lateral_offset,
    (k + 0.5) spacing, 0), yaw 0 (spec section 3)."""
    return _map(staggered_positions(n, spacing, lateral_offset))


def grid_map(columns: int, rows: int, spacing: float) -> LandmarkMap:
    """``columns`` landmarks along X_L times ``rows`` along Y_L, ``spacing`` metres apart,
    ids row by row from the origin."""
    n = columns * rows
    if n > 2 ** ID_BITS:
        raise ValueError(f"{columns}x{rows} = {n} landmarks, but {ID_BITS} id bits number at most {2 ** ID_BITS}")
    return _map(grid_positions(n, spacing, columns))


@dataclass(frozen=True)
class SurveyedMap:
    """``landmarks`` (LandmarkMap), ``o_la`` (rad, or None for an arbitrary local frame),
    ``origin_lla`` (lat, lon rad, height m of L's origin, or None) and notes."""

    landmarks: LandmarkMap
    o_la: float | None
    origin_lla: np.ndarray | None
    notes: tuple[str, ...]


def read_survey(path) -> tuple[dict[int, dict[int, np.ndarray]], str]:
    """``({id: {corner: (3,)}}, "local" | "lla")`` from a survey CSV (lat/lon in radians)."""
    path = Path(path)
    text = read_text(path, MAX_TABLE_BYTES, FlightFormatError)
    rows = list(csv.reader(text.splitlines()))
    rows = [(i, r) for i, r in enumerate(rows, 1) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise FlightFormatError(f"{path}: empty survey")
    header = [h.strip() for h in rows[0][1]]
    if header == ["id", "corner", "x", "y", "z"]:
        kind = "local"
    elif header == ["id", "corner", "lat", "lon", "alt"]:
        kind = "lla"
    else:
        raise FlightFormatError(f"{path}:{rows[0][0]}: expected the header id,corner,x,y,z or id,corner,lat,lon,alt, "
                                f"got {','.join(header)}")
    out: dict[int, dict[int, np.ndarray]] = {}
    for line, r in rows[1:]:
        if len(r) != 5:
            raise FlightFormatError(f"{path}:{line}: expected 5 values, got {len(r)}")
        try:
            lid, k = int(r[0]), int(r[1])
        except ValueError:
            raise FlightFormatError(f"{path}:{line}: id and corner must be integers, got {r[0]!r}, {r[1]!r}") from None
        try:
            v = np.array([float(x) for x in r[2:]])
        except ValueError:
            raise FlightFormatError(f"{path}:{line}: expected numbers, got {','.join(r[2:])}") from None
        if not np.all(np.isfinite(v)):
            raise FlightFormatError(f"{path}:{line}: not finite")
        if kind == "lla":
            if abs(v[0]) > 90 or abs(v[1]) > 180:
                raise FlightFormatError(f"{path}:{line}: lat/lon out of range (degrees expected)")
            v[:2] = np.radians(v[:2])
        if k in out.setdefault(lid, {}):
            raise FlightFormatError(f"{path}:{line}: landmark {lid} corner {k} surveyed twice")
        out[lid][k] = v
    return out, kind


def survey_map(path, square_size: float = SQUARE_SIZE, enu: bool = False,
               placement_sigma: float | None = None) -> SurveyedMap:
    """A landmark map from a survey file (see the module docstring).  ``enu``: the local x, y,
    z are east, north, up (so O_LA follows)."""
    path = Path(path)
    pts, kind = read_survey(path)
    ci, ri = SQUARES[0] - 1, SQUARES[1] - 1
    own = {k: np.array([(k % ci) * square_size, (k // ci) * square_size]) for k in range(ci * ri)}
    ids = sorted(pts)
    for lid in ids:
        if not 0 <= lid < 2 ** ID_BITS:
            raise FlightFormatError(f"{path}: landmark id {lid} outside 0..{2 ** ID_BITS - 1}")
        if 0 not in pts[lid]:
            raise FlightFormatError(f"{path}: landmark {lid}: corner 0 not surveyed")
        if len(pts[lid]) < 2:
            raise FlightFormatError(f"{path}: landmark {lid}: needs a second surveyed corner for its yaw")
        bad = [k for k in pts[lid] if k not in own]
        if bad:
            raise FlightFormatError(f"{path}: landmark {lid}: corner {bad[0]} is not an inner corner (0..{ci * ri - 1})")
    origin_lla = None
    first = ids[0]
    if kind == "lla":
        origin_lla = pts[first][0].copy()
        local = {lid: {k: lla_to_enu(v, origin_lla) for k, v in c.items()} for lid, c in pts.items()}
    else:
        o = pts[first][0]
        local = {lid: {k: v - o for k, v in c.items()} for lid, c in pts.items()}
    notes = []

    def yaw_of(c):
        """Yaw of one sheet in the local frame: mean over its extra corners of the bearing of
        (p_k - p_0) minus the bearing of the same offset in the sheet's own axes."""
        angs = []
        for k, p in c.items():
            if k == 0:
                continue
            d = p[:2] - c[0][:2]
            angs.append(math.atan2(d[1], d[0]) - math.atan2(own[k][1], own[k][0]))
        return float(np.angle(np.mean(np.exp(1j * np.array(angs)))))

    o_la = None
    if kind == "lla" or enu:
        o_la = yaw_of(local[first])         # landmark 0's x axis from east = its y axis from north
        R = rot_z(-o_la)                    # v_L = Rz(O_LA)^T v_ENU
        local = {lid: {k: R @ v for k, v in c.items()} for lid, c in local.items()}
        notes.append(f"O_LA {o_la:.6f} rad ({math.degrees(o_la):.3f} deg) from the survey: landmark {first}'s "
                     "y axis, counter-clockwise from north")
    positions, yaws = [], []
    for lid in ids:
        c = local[lid]
        yaw = wrap_angle(yaw_of(c)) if not (o_la is not None and lid == first) else 0.0
        positions.append(c[0])
        yaws.append(float(yaw))
        for k, p in c.items():
            if k == 0:
                continue
            expected = float(np.linalg.norm(own[k]))
            got = float(np.linalg.norm(p[:2] - c[0][:2]))
            if abs(got - expected) > SURVEY_CHECK_TOL:
                notes.append(f"landmark {lid}: corners 0 and {k} are {got:.3f} m apart on the ground, the board says "
                             f"{expected:.3f} m (a survey error, or another square size?)")
            if abs(p[2] - c[0][2]) > SURVEY_CHECK_TOL:
                notes.append(f"landmark {lid}: corner {k} is {p[2] - c[0][2]:+.3f} m above corner 0: the sheet is not flat")
    lmap = _map(np.array(positions), np.array(yaws), square_size, placement_sigma, ids)
    return SurveyedMap(lmap, o_la, origin_lla, tuple(notes))


def corner_L(landmarks: LandmarkMap, landmark_id: int, k: int) -> np.ndarray:
    """Inner corner k of a landmark in L (3,)."""
    return landmarks.corners_L(landmark_id)[k]
