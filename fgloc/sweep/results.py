"""The resumable results log: one JSON line per finished run (``results.jsonl``).

Each finished run is appended as one complete line with :func:`fgloc.atomic.append_line`
(one ``write`` on an ``O_APPEND`` descriptor, fsynced), so a sweep killed at any moment
leaves every finished run on disk, and at worst one torn final line.  On restart
:meth:`ResultsLog.load` drops a torn final line (rewriting the file atomically without it),
keeps the first row of every key (so a run recorded twice, e.g. by two sweeps writing one
log, counts once) and the runner skips every key already there.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterable

from fgloc.atomic import append_line, write_text
from fgloc.errors import FglocError
from fgloc.fileio import MAX_CSV_BYTES, read_text

RESULTS_NAME = "results.jsonl"


class ResultsError(FglocError):
    """The results log is unreadable or corrupt (other than a torn final line)."""


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        return _clean(value.item())
    return value


def encode_row(row: dict[str, Any]) -> str:
    """One JSON line (no newline), keys sorted, NaN/inf as null; floats keep full precision."""
    return json.dumps(_clean(row), sort_keys=True, separators=(",", ":"), allow_nan=False)


#: The text fields of a results row; every other field is a number (or null).
_TEXT_FIELDS = ("key", "estimator", "status", "error")


def _check_row(row: dict) -> None:
    """ValueError naming the field of a row that the report could not use."""
    if not isinstance(row.get("estimator"), str):
        raise ValueError("'estimator' missing or not a string")
    if not isinstance(row.get("params"), dict):
        raise ValueError("'params' missing or not a mapping")
    for name in ("status", "error"):
        if row.get(name) is not None and not isinstance(row[name], str):
            raise ValueError(f"'{name}' is not a string")
    for name, value in row.items():
        if name in _TEXT_FIELDS or name == "params":
            continue
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ValueError(f"'{name}' = {str(value)[:30]!r} is not a number")


class ResultsLog:
    """The rows of one sweep output folder's ``results.jsonl``.

    Parameters
    ----------
    path : the log file (created on first append)
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.rows: dict[str, dict[str, Any]] = {}
        self.duplicates = 0
        self.repaired = False
        self.line_of: dict[str, int] = {}

    def load(self) -> "ResultsLog":
        """Read the log (missing file = empty).  A torn last line (no newline, not valid JSON)
        is removed; any other bad line raises :class:`ResultsError` naming the line."""
        self.rows, self.duplicates, self.repaired = {}, 0, False
        self.line_of: dict[str, int] = {}
        if not self.path.exists():
            return self
        text = read_text(self.path, MAX_CSV_BYTES, ResultsError)
        lines = text.split("\n")
        torn = lines[-1] != ""                      # the final line lacks its newline
        good: list[str] = []
        for no, line in enumerate(lines[:-1] if not torn else lines, start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                if not isinstance(row, dict) or not isinstance(row.get("key"), str):
                    raise ValueError("not a row with a 'key'")
            except ValueError as exc:
                if torn and no == len(lines):
                    self.repaired = True           # a write cut short by a kill: drop it
                    continue
                raise ResultsError(f"{self.path}: line {no}: not a results row ({exc}); "
                                   "fix or delete the line to resume") from None
            good.append(line)
            self.line_of.setdefault(row["key"], no)
            if row["key"] in self.rows:
                self.duplicates += 1
                continue
            self.rows[row["key"]] = row
        if torn:
            # rewrite without the torn tail (or just add the missing newline), so the next append
            # starts on a fresh line
            write_text(self.path, "".join(g + "\n" for g in good))
            self.repaired = True
        return self

    @property
    def keys(self) -> set[str]:
        return set(self.rows)

    def append(self, row: dict[str, Any]) -> None:
        """Append one finished run (atomically, fsynced) unless its key is already logged."""
        if row["key"] in self.rows:
            self.duplicates += 1
            return
        line = encode_row(row)
        append_line(self.path, line)
        self.rows[row["key"]] = json.loads(line)         # as a reload would read it

    def checked(self, keys: Iterable[str]) -> list[dict[str, Any]]:
        """:meth:`ordered`, each row checked to be one a report can use (an estimator, params,
        numbers where numbers belong); :class:`ResultsError` naming the line otherwise."""
        rows = self.ordered(keys)
        for row in rows:
            try:
                _check_row(row)
            except ValueError as exc:
                raise ResultsError(f"{self.path}: line {self.line_of.get(row['key'], '?')}: not a results row "
                                   f"({exc}); fix or delete the line") from None
        return rows

    def ordered(self, keys: Iterable[str]) -> list[dict[str, Any]]:
        """The logged rows of ``keys``, in that order (keys not logged are skipped)."""
        return [self.rows[k] for k in keys if k in self.rows]
