"""Atomic file writes: write to a temporary file beside the target, then rename; and atomic
sets of files: write a whole folder beside the target, then swap it in.

A crash or an error half way never leaves a half-written file (or a folder mixing new files
with old ones), and never destroys what was there before.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Iterator


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Read once at import: reading it means setting it, which would race with other threads
#: creating files if done on every write.
_UMASK = _read_umask()


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; on success rename it onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual mode
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically.  Characters that stand for undecodable
    bytes of a file name (a path that is not UTF-8, decoded by Python with surrogate escapes)
    are written back as those bytes, not refused."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8", errors="surrogateescape")
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def append_line(path: str | Path, line: str) -> None:
    """Append one complete line to ``path`` and fsync it (for resumable result logs).

    The line is written in a single ``write`` call on an ``O_APPEND`` descriptor, so
    concurrent appenders never interleave within a line.
    """
    if not line.endswith("\n"):
        line += "\n"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.write(fd, line.encode("utf-8"))
        os.fsync(fd)
    finally:
        os.close(fd)


#: A temporary folder of :func:`atomic_folder` whose name carries no process id (written by an
#: older version) is stale once it is this old (s).
STALE_AGE = 3600.0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:        # another user's process: alive
        return True
    return True


def remove_stale(path: str | Path) -> list[Path]:
    """Remove the temporary folders :func:`atomic_folder` left beside ``path`` when its process
    was killed (``.NAME.new-PID-*`` and ``.NAME.old-PID-*`` of a process no longer running; ones
    without a process id once older than :data:`STALE_AGE`).  Returns what was removed."""
    path = Path(path)
    removed = []
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        rest = None
        for kind in (".new-", ".old-"):
            if entry.name.startswith(f".{path.name}{kind}"):
                rest = entry.name[len(path.name) + 1 + len(kind):]
        if rest is None or entry.is_symlink() or not entry.is_dir():
            continue
        pid_text = rest.split("-", 1)[0]
        if pid_text.isdigit() and "-" in rest:
            stale = int(pid_text) != os.getpid() and not _alive(int(pid_text))
        else:
            try:
                stale = time.time() - entry.stat().st_mtime > STALE_AGE
            except OSError:
                continue
        if stale:
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


@contextlib.contextmanager
def atomic_folder(path: str | Path) -> Iterator[Path]:
    """Yield a new, empty temporary folder beside ``path``; when the block succeeds it takes
    the place of ``path`` (the old folder, if any, is removed), so readers see either every
    old file or every new one, never a mix.  When the block raises (an error, Ctrl-C), the
    temporary folder is removed and ``path`` is left as it was; the ones a killed process
    left are removed by the next call (:func:`remove_stale`).

    The swap is two renames in one folder (old out of the way, new in): a reader in between
    finds no folder at all, never a partial one; if the second rename fails, the old folder
    is put back.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.new-{os.getpid()}-", dir=path.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_UMASK)          # mkdtemp makes 0700; give the usual mode
        if path.exists() or path.is_symlink():
            parked = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-{os.getpid()}-", dir=path.parent))
            old = parked / path.name
            os.rename(path, old)
            try:
                os.rename(tmp, path)
            except BaseException:
                os.rename(old, path)
                raise
            shutil.rmtree(parked, ignore_errors=True)
        else:
            os.rename(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
