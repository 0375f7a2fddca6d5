"""Bounded reads of regular files: what every reader of a user's file goes through.

A path a user names may be a FIFO (reading it would wait for ever), a device such as
``/dev/zero`` (endless bytes), a folder, or a file far larger than any flight file.  These
are refused at once, with one line naming the file, before any byte is read: the file is
opened without blocking, checked with ``fstat`` on the descriptor itself (so a symlink is
judged by what it points to, and nothing can be swapped in between), and read to at most
``limit`` bytes.  Only the standard library here.
"""
from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import Iterator

#: Size limits per kind of file (bytes).  Far above any real flight (an hour of 50 Hz
#: telemetry is ~20 MB, a YAML file a few kB) and far below what would exhaust memory.
MAX_YAML_BYTES = 16 * 2**20
MAX_CSV_BYTES = 2 * 2**30
MAX_JSON_BYTES = 256 * 2**20
MAX_LOG_BYTES = 8 * 2**30
MAX_IMAGE_BYTES = 512 * 2**20
#: Small tables a user names on the command line: a landmark survey, a video's timestamps, an
#: RTK solution (an hour at 10 Hz is ~5 MB).
MAX_TABLE_BYTES = 256 * 2**20

_KINDS = ((stat.S_ISDIR, "is a folder, expected a file"),
          (stat.S_ISFIFO, "is a named pipe (FIFO), expected a regular file"),
          (stat.S_ISCHR, "is a character device, expected a regular file"),
          (stat.S_ISBLK, "is a block device, expected a regular file"),
          (stat.S_ISSOCK, "is a socket, expected a regular file"))


def _size_text(n: int) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("kiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} bytes"


def special_kind(mode: int) -> str | None:
    """What is wrong with a file of this ``st_mode`` (None for a regular file)."""
    for test, msg in _KINDS:
        if test(mode):
            return msg
    return None if stat.S_ISREG(mode) else "is not a regular file"


def check_regular(path: str | Path, limit: int, error=OSError) -> int:
    """Size in bytes of the regular file ``path``; raise ``error(message)`` (the message starts
    with the path) when it is missing, special (FIFO, device, socket, folder) or over ``limit``.
    Does not open the file, so it never blocks."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: file not found") from None
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    _check_stat(path, st, limit, error)
    return int(st.st_size)


def _check_stat(path: Path, st, limit: int, error) -> None:
    """Raise ``error`` for a special file or one over ``limit`` bytes, from its ``os.stat``."""
    bad = special_kind(st.st_mode)
    if bad:
        raise error(f"{path}: {bad}")
    if st.st_size > limit:
        raise error(f"{path}: {_size_text(st.st_size)}, more than the {_size_text(limit)} a file of this kind "
                    "may have")


def iter_chunks(path: str | Path, limit: int, error=OSError, size: int = 1 << 22) -> Iterator[bytes]:
    """The bytes of the regular file ``path`` in chunks of at most ``size``, at most ``limit``
    of them in all: for readers that stream a large file instead of holding it whole.

    Raises ``error(message)`` (message starting with the path) for a missing or unreadable
    file, a folder, a FIFO, a device or a socket (refused without waiting on it, before any
    byte is read), and a file larger than ``limit`` (also one that grows past it while being
    read).
    """
    path = Path(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise error(f"{path}: file not found") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, expected a file") from None
    except OSError as exc:
        if exc.errno == errno.ENXIO:          # a socket, or a FIFO opened without a writer
            raise error(f"{path}: is not a regular file") from None
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        try:
            st = os.fstat(fd)
        except OSError as exc:
            raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
        _check_stat(path, st, limit, error)
        total = 0
        while True:
            try:
                chunk = os.read(fd, min(size, limit + 1 - total))
            except OSError as exc:
                raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
            if not chunk:
                return
            total += len(chunk)
            if total > limit:
                raise error(f"{path}: more than the {_size_text(limit)} a file of this kind may have")
            yield chunk
    finally:
        os.close(fd)


def read_limited(path: str | Path, limit: int, error=OSError) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Raises ``error(message)`` (message starting with the path) for a missing or unreadable
    file, a folder, a FIFO, a device or a socket (refused without waiting on it), and a file
    larger than ``limit`` (also one that grows past it while being read).
    """
    return b"".join(iter_chunks(path, limit, error, 1 << 24))


def read_head(path: str | Path, n: int, error=OSError) -> bytes:
    """The first ``n`` bytes (fewer for a shorter file) of the regular file ``path``, with the
    checks of :func:`iter_chunks` (a file of any size is accepted: only its head is read)."""
    chunks = iter_chunks(path, 2**62, error, n)
    try:
        return next(chunks, b"")
    finally:
        chunks.close()


def read_text(path: str | Path, limit: int, error=OSError) -> str:
    """The UTF-8 text (a leading BOM dropped) of the regular file ``path`` of at most ``limit``
    bytes (:func:`read_limited`); ``error`` names the line of a byte that is not UTF-8."""
    data = read_limited(path, limit, error)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise error(f"{path}: line {line}: not UTF-8 text (invalid byte at offset {exc.start})") from None
