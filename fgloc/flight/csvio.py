"""The strict CSV engine: a table of named columns with the line number of every row, typed
column readers that name file, line and column on error, and exact (``repr``) cell writers."""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgloc.flight.textio import _MAX_INT, _NAN, _NUMBER, _NUMBER_COLUMN, _err, _read_text, _show, _split_lines


@dataclass
class _Table:
    """A parsed CSV file: header names -> column index, data rows with their line numbers."""

    path: Path
    header_line: int
    columns: dict[str, int]
    rows: list[list[str]]
    lines: list[int]

    def __len__(self):
        return len(self.rows)

    def has(self, name):
        return name in self.columns

    def _cells(self, name):
        j = self.columns[name]
        return [r[j] for r in self.rows]

    def floats(self, name, allow_nan=False, what=None) -> np.ndarray:
        cells = self._cells(name)
        if not cells:
            return np.zeros(0)
        if _NUMBER_COLUMN.fullmatch("\n".join(cells)):       # fast path: one regex per column
            values = np.array(cells, dtype=float)
            if np.all(np.isfinite(values)):
                return values
        out = np.empty(len(cells))
        for i, c in enumerate(cells):
            if _NUMBER.fullmatch(c):
                v = float(c)
                if not math.isfinite(v):
                    raise _err(self.path, f"number out of range, got {_show(c)}", self.lines[i], name)
            elif allow_nan and _NAN.fullmatch(c):
                v = math.nan
            else:
                what = what or ("a number or nan" if allow_nan else "a finite number")
                raise _err(self.path, f"expected {what}, got {_show(c)}", self.lines[i], name)
            out[i] = v
        return out

    def limit(self, name, values, lo, hi, unit="", why=""):
        """Refuse the first value of column ``name`` outside [lo, hi] (physical plausibility)."""
        values = np.asarray(values, float)
        bad = np.flatnonzero(~((values >= lo) & (values <= hi)))
        if len(bad):
            i = int(bad[0])
            raise _err(self.path, f"{name} = {float(values[i])!r} is outside the plausible range "
                       f"[{lo:g}, {hi:g}]{' ' + unit if unit else ''}{'; ' + why if why else ''}",
                       self.lines[i], name)
        return values

    def ints(self, name, minimum=None) -> np.ndarray:
        what = "an integer" if minimum is None else f"an integer >= {minimum}"
        values = self.floats(name, what=what)
        bad = (values != np.round(values)) | (np.abs(values) > _MAX_INT)
        if minimum is not None:
            bad |= values < minimum
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise _err(self.path, f"expected {what}, got {_show(self._cells(name)[i])}", self.lines[i], name)
        return values.astype(np.int64)

    def strings(self, name) -> list[str]:
        return self._cells(name)

    def require_group(self, names, what):
        """All of ``names`` or none: returns True when present."""
        present = [n for n in names if n in self.columns]
        if present and len(present) != len(names):
            missing = [n for n in names if n not in self.columns]
            raise _err(self.path, f"{what}: columns {','.join(names)} come all or none; missing "
                       f"{','.join(missing)}", self.header_line)
        return bool(present)

    def increasing(self, name, values, strict=True):
        d = np.diff(values)
        bad = d <= 0 if strict else d < 0
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0]) + 1
            rel = "after" if strict else "at or after"
            raise _err(self.path, f"{name} = {float(values[i])!r} is not {rel} {float(values[i - 1])!r} on line "
                       f"{self.lines[i - 1]}; expected {'strictly increasing' if strict else 'non-decreasing'} "
                       f"{name}", self.lines[i], name)

    def min_rows(self, n, what="data rows"):
        if len(self.rows) < n:
            raise _err(self.path, f"expected at least {n} {what}, got {len(self.rows)}")


def _read_csv(path: Path, required, any_of: bool = False) -> _Table:
    """The table of ``path`` whose header has every column of ``required`` (``any_of``: at
    least one of them)."""
    text = _read_text(path)
    header, header_line, rows, lines = None, 0, [], []
    for n, line in _split_lines(text):
        if "\r" in line:
            raise _err(path, "carriage return inside a line (expected LF or CRLF line endings)", n)
        if '"' not in line:
            cells = line.split(",")
        else:                                   # quoted cells (e.g. a file name with a comma)
            try:
                cells = next(csv.reader([line], strict=True))
            except (csv.Error, StopIteration) as exc:
                raise _err(path, f"malformed CSV ({exc})", n) from None
        cells = [c.strip() for c in cells]
        if header is None:
            header, header_line = cells, n
            continue
        if len(cells) != len(header):
            raise _err(path, f"expected {len(header)} comma-separated cells as in the header "
                       f"(line {header_line}), got {len(cells)}", n)
        rows.append(cells)
        lines.append(n)
    if header is None:
        raise _err(path, f"no header, expected a first line '{','.join(required)}'")
    columns = {}
    for j, name in enumerate(header):
        if not name:
            raise _err(path, f"empty column name (column {j + 1}) in the header", header_line)
        if name in columns:
            raise _err(path, f"duplicate column {_show(name)} in the header", header_line)
        columns[name] = j
    missing = [c for c in required if c not in columns]
    if any_of and len(missing) == len(required):
        raise _err(path, f"expected a header with one of the columns {', '.join(required)}, got "
                   f"{_show(','.join(header), 60)}", header_line)
    if any_of:
        missing = []
    if missing and len(missing) == len(required):
        raise _err(path, f"expected a header line '{','.join(required)}', got {_show(','.join(header), 60)}",
                   header_line)
    if missing:
        raise _err(path, f"missing column(s) {','.join(missing)}; expected a header with "
                   f"{','.join(required)}", header_line)
    return _Table(path, header_line, columns, rows, lines)


def _csv_text(header, columns) -> str:
    """CSV text from a header and per-column lists of already formatted cells."""
    lines = [",".join(header)]
    lines.extend(",".join(row) for row in zip(*columns))
    return "\n".join(lines) + "\n"


def _floats_cells(a) -> list[str]:
    """``repr`` of each float: the shortest text that reads back bit-equal."""
    return [repr(v) for v in np.asarray(a, dtype=float).tolist()]


def _ints_cells(a) -> list[str]:
    return [str(int(v)) for v in np.asarray(a).tolist()]


def _finite(name, *arrays):
    for a in arrays:
        if a is not None and not np.all(np.isfinite(np.asarray(a, dtype=float))):
            raise ValueError(f"{name}: contains NaN or inf; the flight format allows finite numbers only")


def _check_unit(path, q, lines, tol):
    bad = np.flatnonzero(np.abs(np.linalg.norm(q, axis=1) - 1.0) > tol)
    if len(bad):
        i = int(bad[0])
        raise _err(path, f"quaternion norm {np.linalg.norm(q[i]):.6g}, expected a unit quaternion "
                   f"(to {tol:g})", lines[i])
