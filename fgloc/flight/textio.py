"""The text core of the flight readers: a file's UTF-8 text and the one-line error message
naming the file, line, column or key (flight-format conventions in :mod:`fgloc.flight`)."""
from __future__ import annotations

import re
from pathlib import Path

from fgloc.errors import FlightFormatError
from fgloc.fileio import MAX_CSV_BYTES, read_limited

_MAX_INT = 2**53            # integers must be exactly representable as float64

_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_NUMBER = re.compile(_NUM)
_NUMBER_COLUMN = re.compile(rf"(?:{_NUM}\n)*{_NUM}")
_NAN = re.compile(r"[+-]?nan", re.IGNORECASE)
_CORNER = re.compile(r"([uv])(\d+)")


def _err(path, msg, line=None, column=None, key=None) -> FlightFormatError:
    where = str(path)
    if line is not None:
        where += f": line {line}"
    if column is not None:
        where += f", column '{column}'"
    if key is not None:
        where += f", key '{key}'"
    return FlightFormatError(f"{where}: {msg}")


def _show(value, limit=40) -> str:
    try:
        s = repr(value)
    except Exception:  # e.g. an int too long to print
        s = f"<{type(value).__name__}>"
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _read_text(path: Path, limit: int = MAX_CSV_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (at most ``limit`` bytes; FIFOs, devices
    and folders refused at once, :mod:`fgloc.fileio`)."""
    data = read_limited(path, limit, FlightFormatError)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise _err(path, f"not UTF-8 text (invalid byte at offset {exc.start})", line=line) from None


def _split_lines(text: str):
    """(line number, line) for every non-blank, non-comment line; LF or CRLF endings."""
    for n, raw in enumerate(text.split("\n"), 1):
        line = raw[:-1] if raw.endswith("\r") else raw
        s = line.strip()
        if s and not s.startswith("#"):
            yield n, line
