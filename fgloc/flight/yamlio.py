"""The strict YAML engine: a file's data with the line of every key path (for messages naming
file, line and key), typed value readers, and YAML 1.1 float literals that read back bit-equal."""
from __future__ import annotations

import difflib
import math
from pathlib import Path

import numpy as np

from fgloc.errors import FlightFormatError
from fgloc.fileio import MAX_YAML_BYTES
from fgloc.flight.textio import _MAX_INT, _NUMBER, _err, _read_text, _show
from fgloc.strict_yaml import YamlSyntaxError
from fgloc.strict_yaml import parse as parse_yaml


def _key_text(keys) -> str:
    out = ""
    for k in keys:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out


class _Yaml:
    """A YAML file's data plus the line of every key path, for messages."""

    def __init__(self, path: Path):
        self.path = path
        text = _read_text(path, MAX_YAML_BYTES)
        try:
            self.data, self.lines = parse_yaml(text)
        except YamlSyntaxError as exc:
            raise _err(path, f"not valid YAML ({exc.problem})", exc.line) from None

    def error(self, keys, msg) -> FlightFormatError:
        keys = tuple(keys)
        line = None
        for n in range(len(keys), 0, -1):
            if keys[:n] in self.lines:
                line = self.lines[keys[:n]]
                break
        return _err(self.path, msg, line, key=_key_text(keys) if keys else None)

    def mapping(self, value, keys=(), allowed=None, required=()) -> dict:
        if value is None and not keys:
            value = {}
        if not isinstance(value, dict):
            where = "" if keys else " at the top level"
            raise self.error(keys, f"expected a mapping{where}, got {type(value).__name__}")
        for k in value:
            if not isinstance(k, str):
                raise self.error(keys, f"keys must be names, got {_show(k)}")
            if allowed is not None and k not in allowed:
                near = difflib.get_close_matches(k, allowed, n=1)
                hint = f"; did you mean '{near[0]}'?" if near else ""
                raise self.error(tuple(keys) + (k,), f"unknown key (expected one of: {', '.join(allowed)}){hint}")
        for k in required:
            if k not in value:
                raise self.error(keys, f"missing key '{k}'" if keys else f"missing key '{k}'")
        return value

    def number(self, value, keys, positive=False, lo=None, hi=None, unit="", why="") -> float:
        if isinstance(value, bool):
            raise self.error(keys, f"expected a number, got {_show(value)}")
        try:
            if isinstance(value, (int, float)):
                v = float(value)
            elif isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
                v = float(value.strip())   # e.g. '1e-05', which YAML 1.1 reads as a string
            else:
                raise self.error(keys, f"expected a number, got {_show(value)}")
        except OverflowError:
            raise self.error(keys, "number out of range") from None
        if not math.isfinite(v):
            raise self.error(keys, f"expected a finite number, got {_show(value)}")
        if positive and not v > 0:
            raise self.error(keys, f"expected a positive number, got {_show(value)}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            rng = f"[{-math.inf if lo is None else lo:g}, {math.inf if hi is None else hi:g}]"
            raise self.error(keys, f"{v!r} is outside the plausible range {rng}{' ' + unit if unit else ''}"
                             f"{'; ' + why if why else ''}")
        return v

    def integer(self, value, keys, minimum=None) -> int:
        v = self.number(value, keys)
        if v != round(v) or abs(v) > _MAX_INT:
            raise self.error(keys, f"expected an integer, got {_show(value)}")
        if minimum is not None and v < minimum:
            raise self.error(keys, f"expected an integer >= {minimum}, got {_show(value)}")
        return int(v)

    def vector(self, value, keys, lengths, bound=None, unit="") -> np.ndarray:
        lengths = (lengths,) if isinstance(lengths, int) else tuple(lengths)
        if not isinstance(value, list) or len(value) not in lengths:
            got = f"a list of {len(value)}" if isinstance(value, list) else type(value).__name__
            want = " or ".join(map(str, lengths))
            raise self.error(keys, f"expected a list of {want} numbers, got {got}")
        lo = None if bound is None else -bound
        return np.array([self.number(v, tuple(keys) + (i,), lo=lo, hi=bound, unit=unit) for i, v in enumerate(value)],
                        dtype=float)

    def matrix(self, value, keys, rows, cols, bound=None) -> np.ndarray:
        if not isinstance(value, list) or len(value) != rows:
            got = f"{len(value)} rows" if isinstance(value, list) else type(value).__name__
            raise self.error(keys, f"expected a {rows}x{cols} matrix (a list of {rows} lists), got {got}")
        return np.stack([self.vector(r, tuple(keys) + (i,), cols, bound) for i, r in enumerate(value)])

    def string(self, value, keys, allow_none=True) -> str | None:
        if value is None and allow_none:
            return None
        if not isinstance(value, str) or (not allow_none and not value.strip()):
            raise self.error(keys, f"expected a string (quote it), got {_show(value)}")
        return value


def _yfloat(x) -> str:
    """A float as a YAML 1.1 float literal that reads back bit-equal."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write non-finite {x!r} to the flight format")
    r = repr(x)
    if "e" in r and "." not in r:
        r = r.replace("e", ".0e", 1)
    return r


def _yvec(a) -> str:
    return "[" + ", ".join(_yfloat(v) for v in np.asarray(a, float).ravel()) + "]"


def _ymat(a) -> str:
    return "[" + ", ".join(_yvec(r) for r in np.asarray(a, float)) + "]"
