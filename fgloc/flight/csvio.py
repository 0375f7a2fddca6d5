"""The strict CSV engine: a table of named columns with the line number of every row, typed
column readers that name file, line and column on error, and exact (``repr``) cell writers."""
from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgloc.errors import FlightFormatError
from fgloc.fileio import MAX_CSV_BYTES, iter_chunks
from fgloc.flight.textio import _MAX_INT, _NAN, _NUMBER, _NUMBER_COLUMN, _err, _show


#: A data line longer than this is no row of any flight file (a garbage or binary file):
#: refused at its line before the rest of the file is read.
MAX_LINE_CHARS = 1 << 20
#: Rows parsed into one block of column arrays at a time while streaming.
_BLOCK_ROWS = 1 << 16
_NUMBER_COLUMN_BYTES = re.compile(_NUMBER_COLUMN.pattern.encode())


@dataclass
class _Table:
    """A parsed CSV file: header names -> column index, each column's cells as one array of
    UTF-8 bytes (``dtype S``: a cell costs its own length, not a Python object), and the line
    number of every data row."""

    path: Path
    header_line: int
    columns: dict[str, int]
    cells: list[np.ndarray]
    lines: np.ndarray

    def __len__(self):
        return len(self.lines)

    def has(self, name):
        return name in self.columns

    def _cell(self, name, i) -> str:
        return self.cells[self.columns[name]][i].decode("utf-8")

    def _cells(self, name):
        return [c.decode("utf-8") for c in self.cells[self.columns[name]].tolist()]

    def floats(self, name, allow_nan=False, what=None) -> np.ndarray:
        col = self.cells[self.columns[name]]
        out = np.empty(len(col))
        for a in range(0, len(col), _BLOCK_ROWS):       # fast path: one regex per block of a column
            block = col[a:a + _BLOCK_ROWS]
            if _NUMBER_COLUMN_BYTES.fullmatch(b"\n".join(block.tolist())):
                values = block.astype(float)
                if np.all(np.isfinite(values)):
                    out[a:a + len(block)] = values
                    continue
            for i, c in enumerate(block.tolist(), a):
                c = c.decode("utf-8")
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
            raise _err(self.path, f"expected {what}, got {_show(self._cell(name, i))}", self.lines[i], name)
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
        if len(self) < n:
            raise _err(self.path, f"expected at least {n} {what}, got {len(self)}")


def _blocks(path: Path):
    """(first line number, text) of consecutive blocks of whole lines of the UTF-8 file
    ``path``, streamed (the file is never held whole); a line over :data:`MAX_LINE_CHARS` is
    refused at once."""
    pending, n0, first = b"", 1, True
    for chunk in iter_chunks(path, MAX_CSV_BYTES, FlightFormatError):
        if first:
            chunk, first = (chunk[3:] if chunk.startswith(b"\xef\xbb\xbf") else chunk), False
        data = pending + chunk
        cut = data.rfind(b"\n")
        if cut < 0:
            pending = data
            if len(pending) > MAX_LINE_CHARS:
                raise _err(path, f"line longer than {MAX_LINE_CHARS} characters: not a CSV file of the flight "
                           "format", n0)
            continue
        pending = data[cut + 1:]
        text = _decode(path, data[:cut], n0)
        yield n0, text
        n0 += text.count("\n") + 1
    if pending:
        yield n0, _decode(path, pending, n0)


def _decode(path: Path, data: bytes, n0: int) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = n0 + data[: exc.start].count(b"\n")
        raise _err(path, f"not UTF-8 text (invalid byte at offset {exc.start} of the line's block)", line=line) from None


def _plain_block(text: str, n0: int, n_cols: int):
    """(column arrays, line numbers) of a block of plain data lines -- no quotes, comments,
    blank lines, spaces, carriage returns or NULs, every line with ``n_cols`` cells -- split
    at once; None when the block is not that plain (then it is read line by line)."""
    if any(c in text for c in ('"', "#", "\r", "\x00", " ", "\t")) or not text or "\n\n" in text \
            or text.startswith("\n") or text.endswith("\n"):
        return None
    n_lines = text.count("\n") + 1
    flat = text.replace("\n", ",").split(",")
    if len(flat) != n_lines * n_cols:
        return None
    buf = np.frombuffer(text.encode("utf-8"), np.uint8)
    ends = np.flatnonzero(buf == ord("\n"))
    commas = np.cumsum(buf == ord(","))
    per_line = np.diff(np.concatenate([[0], commas[ends], [commas[-1]]]))
    if np.any(per_line != n_cols - 1):
        return None
    table = _bytes_array(flat).reshape(n_lines, n_cols)
    return [table[:, j].copy() for j in range(n_cols)], np.arange(n0, n0 + n_lines, dtype=np.int64)


def _read_csv(path: Path, required, any_of: bool = False) -> _Table:
    """Stream the CSV ``path`` into a :class:`_Table` whose header has every column of
    ``required`` (``any_of``: at least one of them): the header is checked before any data
    row is read (a file that is not the expected table is refused at its first line), the rows
    are kept column by column as bytes (a few times the file, not tens of times)."""
    header, header_line, columns = None, 0, {}
    blocks: list[list[np.ndarray]] = []
    block_lines: list[np.ndarray] = []
    rows: list[list[str]] = []
    lines: list[int] = []

    def flush():
        if rows:
            blocks.append([_bytes_array(list(col)) for col in zip(*rows)])
            block_lines.append(np.asarray(lines, np.int64))
            rows.clear()
            lines.clear()

    for n0, text in _blocks(path):
        if header is not None:
            plain = _plain_block(text, n0, len(header))
            if plain is not None:
                flush()
                blocks.append(plain[0])
                block_lines.append(plain[1])
                continue
        for n, raw in enumerate(text.split("\n"), n0):
            if len(raw) > MAX_LINE_CHARS:
                raise _err(path, f"line longer than {MAX_LINE_CHARS} characters: not a CSV file of the flight "
                           "format", n)
            line = raw[:-1] if raw.endswith("\r") else raw
            stripped = line.strip()
            if not stripped or stripped.startswith("#"):
                continue
            if "\r" in line:
                raise _err(path, "carriage return inside a line (expected LF or CRLF line endings)", n)
            if "\x00" in line:
                raise _err(path, "NUL byte in the line: not a CSV text file", n)
            if '"' not in line:
                cells = line.split(",")
            else:                               # quoted cells (e.g. a file name with a comma)
                try:
                    cells = next(csv.reader([line], strict=True))
                except (csv.Error, StopIteration) as exc:
                    raise _err(path, f"malformed CSV ({exc})", n) from None
            if header is None:
                header, header_line = [c.strip() for c in cells], n
                columns = _header_columns(path, header, header_line, required, any_of)
                continue
            if len(cells) != len(header):
                raise _err(path, f"expected {len(header)} comma-separated cells as in the header "
                           f"(line {header_line}), got {len(cells)}", n)
            rows.append([c.strip() for c in cells])
            lines.append(n)
            if len(rows) >= _BLOCK_ROWS:
                flush()
    if header is None:
        raise _err(path, f"no header, expected a first line '{','.join(required)}'")
    flush()
    cells = [np.concatenate([b[j] for b in blocks]) if blocks else np.zeros(0, "S1") for j in range(len(header))]
    line_numbers = np.concatenate(block_lines) if block_lines else np.zeros(0, np.int64)
    blocks.clear()
    return _Table(path, header_line, columns, cells, line_numbers)


def _bytes_array(cells: list[str]) -> np.ndarray:
    try:
        return np.array(cells, dtype="S")
    except UnicodeEncodeError:                  # non-ASCII cells (file names): as UTF-8
        return np.array([c.encode("utf-8") for c in cells], dtype="S")


def _header_columns(path: Path, header: list[str], header_line: int, required, any_of: bool = False) -> dict[str, int]:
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
    return columns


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
