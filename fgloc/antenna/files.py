"""The antenna measurement's files (spec section 6): antenna.yaml (the antenna under test and
the test source), samples.csv (the receiver's sample times) and source.csv (what ``fgloc
source`` writes), through the flight folder's strict YAML and CSV engines
(:mod:`fgloc.flight.yamlio`, :mod:`fgloc.flight.csvio`): one line naming file, line, column
or key on bad input; writes are atomic."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fgloc.atomic import write_text
from fgloc.flight.csvio import _csv_text, _floats_cells, _ints_cells, _read_csv
from fgloc.flight.files import PLAUSIBLE
from fgloc.flight.textio import _err, _show
from fgloc.flight.yamlio import _Yaml, _yfloat, _yvec

#: The file names in the flight folder (spec section 2, v3).
ANTENNA_FILE = "antenna.yaml"
SAMPLES_FILE = "samples.csv"
SOURCE_FILE = "source.csv"

ANTENNA_KEYS = ("aut", "source")
AUT_KEYS = ("origin", "origin_sigma", "yaw")
SOURCE_KEYS = ("lever_arm", "lever_arm_sigma", "axis")
#: max | |axis| - 1 | of antenna.yaml source.axis (a property of the format, not a tuning knob)
AXIS_NORM_TOL = 1e-3
#: m, |lever_arm| beyond this is not a source on a small multi-rotor (a unit mistake)
LEVER_ARM_MAX = 10.0
#: m, the largest sigma accepted for the AUT's survey and the lever arm
SIGMA_MAX = 10.0

SAMPLE_TIME_COLUMNS = ("t", "t_unix")
#: source.csv (spec section 6): the columns fgloc writes, before the passed-through ones.
SOURCE_COLUMNS = ("t", "x", "y", "z", "r", "theta", "phi", "psi", "sigma_x", "sigma_y", "sigma_z", "sigma_r",
                  "sigma_theta", "sigma_phi", "sigma_psi", "in_view")


@dataclass(frozen=True)
class Antenna:
    """antenna.yaml: the AUT's frame in L and the source on the airframe (spec section 6)."""

    aut_origin: np.ndarray                  # (3,) the AUT's reference point in L, metres
    aut_yaw: float = 0.0                    # the AUT's x axis from X_L about Z_L, radians
    aut_origin_sigma: float = 0.0           # m, 1 sigma per axis (its survey)
    lever_arm: np.ndarray = field(default_factory=lambda: np.zeros(3))   # (3,) body FLU, metres
    lever_arm_sigma: float = 0.0            # m, 1 sigma per axis
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))   # (3,) unit, body FLU


def read_antenna(path) -> Antenna:
    """Read antenna.yaml (spec section 6): unknown keys, non-finite numbers, a non-unit axis
    (to :data:`AXIS_NORM_TOL`) are one-line errors naming the file, line and key."""
    y = _Yaml(Path(path))
    d = y.mapping(y.data, (), ANTENNA_KEYS, ANTENNA_KEYS)
    aut = y.mapping(d["aut"], ("aut",), AUT_KEYS, ("origin",))
    src = y.mapping(d["source"], ("source",), SOURCE_KEYS, ("lever_arm", "axis"))
    X = PLAUSIBLE["position"]
    origin = y.vector(aut["origin"], ("aut", "origin"), 3, X, "m")
    yaw = (0.0 if aut.get("yaw") is None else
           y.number(aut["yaw"], ("aut", "yaw"), lo=-2 * math.pi - 1e-6, hi=2 * math.pi + 1e-6, unit="rad",
                    why="yaw is in radians, not degrees"))

    def sigma(m, keys):
        if m.get(keys[-1]) is None:
            return 0.0
        v = y.number(m[keys[-1]], keys, hi=SIGMA_MAX, unit="m")
        if v < 0:
            raise y.error(keys, f"expected a sigma >= 0 (metres), got {v!r}")
        return v

    origin_sigma = sigma(aut, ("aut", "origin_sigma"))
    lever = y.vector(src["lever_arm"], ("source", "lever_arm"), 3, LEVER_ARM_MAX, "m")
    lever_sigma = sigma(src, ("source", "lever_arm_sigma"))
    axis = y.vector(src["axis"], ("source", "axis"), 3, 1.5)
    norm = float(np.linalg.norm(axis))
    if abs(norm - 1.0) > AXIS_NORM_TOL:
        raise y.error(("source", "axis"), f"expected a unit vector (|axis| = 1 to {AXIS_NORM_TOL:g}), "
                      f"got |axis| = {norm:.6g}")
    return Antenna(aut_origin=origin, aut_yaw=yaw, aut_origin_sigma=origin_sigma, lever_arm=lever,
                   lever_arm_sigma=lever_sigma, axis=axis / norm)


def write_antenna(antenna: Antenna, path) -> Path:
    """Write antenna.yaml atomically (floats exact)."""
    axis = np.asarray(antenna.axis, float)
    if not np.all(np.isfinite(axis)) or abs(np.linalg.norm(axis) - 1.0) > AXIS_NORM_TOL:
        raise ValueError(f"Antenna.axis: expected a finite unit vector, got {axis.tolist()}")
    text = ("aut:\n"
            f"  origin: {_yvec(antenna.aut_origin)}   # the AUT's reference point in L, m\n"
            f"  origin_sigma: {_yfloat(antenna.aut_origin_sigma)}\n"
            f"  yaw: {_yfloat(antenna.aut_yaw)}   # the AUT's x axis from X_L about Z_L, rad\n"
            "source:\n"
            f"  lever_arm: {_yvec(antenna.lever_arm)}   # body frame (FLU): body origin -> phase centre, m\n"
            f"  lever_arm_sigma: {_yfloat(antenna.lever_arm_sigma)}\n"
            f"  axis: {_yvec(axis)}   # body frame: the dipole's direction (unit)\n")
    return write_text(path, text)


@dataclass(frozen=True)
class Samples:
    """samples.csv: the sample times on the camera clock and the receiver's other columns,
    as text, in file order (passed through unchanged)."""

    t: np.ndarray                           # (n,) camera-clock seconds
    columns: dict[str, list[str]]           # the passed-through columns (a t_unix among them)
    lines: list[int]                        # the file line of every row (for messages)
    path: str = SAMPLES_FILE

    def __len__(self) -> int:
        return len(self.t)


def read_samples(path, time_origin_unix: float | None = None) -> Samples:
    """Read samples.csv (spec section 6): a ``t`` column (camera clock) or a ``t_unix`` column
    (UTC, needs flight.yaml ``time_origin_unix``: ``t = t_unix - time_origin_unix``), strictly
    increasing and finite; at least one row; every other column kept as text."""
    path = Path(path)
    tab = _read_csv(path, SAMPLE_TIME_COLUMNS, any_of=True)
    has = [c for c in SAMPLE_TIME_COLUMNS if tab.has(c)]
    if not has:
        raise _err(path, "expected a time column 't' (camera clock, s) or 't_unix' (UTC s) in the header",
                   tab.header_line)
    if len(has) == 2:
        raise _err(path, "has both 't' and 't_unix': give one time column (the camera clock t or the UTC t_unix)",
                   tab.header_line)
    tab.min_rows(1, "samples")
    name = has[0]
    T = PLAUSIBLE["time"]
    t = tab.limit(name, tab.floats(name), -T if name == "t" else 0.0, T, "s")
    tab.increasing(name, t)
    if name == "t_unix":
        if time_origin_unix is None:
            raise _err(path, "gives t_unix (UTC) but flight.yaml has no time_origin_unix (the UTC time of "
                       "camera time 0) to put them on the camera clock", tab.header_line, "t_unix")
        t = t - float(time_origin_unix)
    keep = {c: tab.strings(c) for c in tab.columns if c != "t"}
    return Samples(t=t, columns=keep, lines=list(tab.lines), path=str(path))


def write_samples(t, path, columns: dict | None = None, unix: bool = False) -> Path:
    """Write samples.csv atomically: ``t`` (or ``t_unix`` with ``unix``) and extra columns
    (name -> values, written with ``repr`` when numeric)."""
    t = np.asarray(t, float)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("samples: times must be finite and strictly increasing")
    header = ["t_unix" if unix else "t"]
    cols = [_floats_cells(t)]
    for name, values in (columns or {}).items():
        header.append(name)
        cols.append([v if isinstance(v, str) else repr(float(v)) for v in values])
    return write_text(path, _csv_text(header, cols))


def write_source(path, t, values: dict, in_view, passthrough: dict | None = None) -> Path:
    """Write source.csv atomically (spec section 6): ``t``, then ``values`` for every other
    column of :data:`SOURCE_COLUMNS` but ``in_view`` (arrays (n,); an infinite sigma as
    ``inf``), ``in_view`` (0/1), then the passed-through columns unchanged.  A passed-through
    column whose name is one of fgloc's is refused (ValueError): it would be ambiguous."""
    passthrough = passthrough or {}
    clash = [c for c in passthrough if c in SOURCE_COLUMNS]
    if clash:
        raise ValueError(f"samples column {clash[0]!r} has the name of a source.csv column")
    t = np.asarray(t, float)
    cols = [_floats_cells(t)]
    for name in SOURCE_COLUMNS[1:-1]:
        v = np.asarray(values[name], float)
        if v.shape != t.shape or np.any(np.isnan(v)):
            raise ValueError(f"source.csv column {name}: expected {len(t)} numbers (no NaN)")
        cols.append(_floats_cells(v))
    cols.append(_ints_cells(np.asarray(in_view, int)))
    header = list(SOURCE_COLUMNS) + list(passthrough)
    cols += [list(v) for v in passthrough.values()]
    return write_text(path, _csv_text(header, cols))


def read_source(path) -> dict[str, np.ndarray]:
    """source.csv's fgloc columns as float arrays (``inf`` read back), for reports and tests."""
    path = Path(path)
    tab = _read_csv(path, SOURCE_COLUMNS)
    out = {}
    for c in SOURCE_COLUMNS:
        cells = tab.strings(c)
        try:
            out[c] = np.array([float(v) for v in cells])
        except ValueError:
            bad = next(i for i, v in enumerate(cells) if not _is_float(v))
            raise _err(path, f"expected a number, got {_show(cells[bad])}", tab.lines[bad], c) from None
        if np.any(np.isnan(out[c])):
            i = int(np.flatnonzero(np.isnan(out[c]))[0])
            raise _err(path, "expected a number, got nan", tab.lines[i], c)
    return out


def _is_float(v: str) -> bool:
    try:
        float(v)
        return True
    except ValueError:
        return False
