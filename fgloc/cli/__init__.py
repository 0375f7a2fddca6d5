"""The ``fgloc`` command line: one module per command in this package.

Each module defines ``register(subparsers)`` which adds its sub-parser and sets
``func=run``; ``run(args) -> int`` parses nothing itself and calls one library function.
Modules are discovered automatically, so adding a command is adding a file.
User errors (:class:`~fgloc.errors.FglocError`) are printed as one line, exit status 1.

Conventions, the same for every command: results (tables, summaries, the description of a
flight) go to stdout, status lines (progress bars, what was detected, skipped or written,
warnings) to stderr (:func:`status`); long commands take ``--no-progress``; ``--json``
(:func:`add_json_flag`, :func:`emit_json`) prints the command's summary as one JSON object on
stdout and moves the human-readable result lines to stderr; a closed stdout pipe
(``fgloc check F | head -1``) ends the command quietly with exit status 141 (128 + SIGPIPE,
as a Unix tool killed by SIGPIPE).
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import pkgutil
import re
import sys

from fgloc import __version__
from fgloc.errors import FglocError


#: Exit status after stdout was closed by its reader (128 + SIGPIPE).
EXIT_BROKEN_PIPE = 141


def status(message: str) -> None:
    """A status line (not a result): to stderr."""
    print(message, file=sys.stderr, flush=True)


def finite_float(option: str):
    """argparse ``type`` of a number option: a finite float; ``nan``, ``inf``, an overflowing
    literal such as ``1e309`` or a word is the user error "OPTION: expected a finite number"
    (one line, exit status 1, as every other user error)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise FglocError(f"{option}: expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise FglocError(f"{option}: expected a finite number, got {text!r}")
        return value
    parse.__name__ = "number"
    return parse


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    """The ``--json`` option of a command whose summary :func:`emit_json` prints."""
    parser.add_argument("--json", action="store_true",
                        help="print the summary as one JSON object on stdout (human-readable lines go to stderr)")


def result_printer(args):
    """Where a command's human-readable result lines go: stdout, or stderr under ``--json``."""
    return status if getattr(args, "json", False) else print


def emit_json(summary) -> None:
    """Print ``summary`` as indented JSON on stdout (non-finite numbers as null)."""
    from fgloc.flight import json_safe
    print(json.dumps(json_safe(summary), indent=2, allow_nan=False))


class ArgumentParser(argparse.ArgumentParser):
    """argparse that reads a value starting with a minus sign and a digit as a value, not an
    option, wherever it stands: ``--origin -35.36,149.16,580`` (a southern latitude),
    ``--o-la -0.3``, ``--utc-offset -05:00``, ``--lever-arm -0.1,0,0.2``.  (argparse itself
    takes only a lone ``-35.36`` as a number.)  Every sub-command's parser is one too."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_VALUE


#: A token that is a value: a minus sign, then a number, a list of numbers or a clock time.
NEGATIVE_VALUE = re.compile(r"^-\.?\d[\d.,:eE+\-]*$")


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="fgloc",
        description="Localise a multi-rotor from a downward camera, printed landmarks and telemetry.",
    )
    parser.add_argument("--version", action="version", version=f"fgloc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    for stream in (sys.stdout, sys.stderr):     # a path that is not UTF-8 prints as \xff, never a traceback
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):
                pass
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:2] == ["plan", "scan"]:              # `fgloc plan scan ...` is the command plan-scan
        argv = ["plan-scan"] + argv[2:]
    try:
        args = parser.parse_args(argv)
    except FglocError as exc:                # an option's value refused by its type (finite_float)
        print(f"fgloc: error: {exc}", file=sys.stderr)
        return 1
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()               # a closed pipe shows here, inside the handler below
        return code
    except BrokenPipeError:
        # the reader of stdout went away (e.g. `| head -1`): stop quietly; point stdout at
        # /dev/null so the interpreter's final flush does not complain again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except FglocError as exc:
        print(f"fgloc: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:     # e.g. an --out folder that cannot be created, a full disk
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"fgloc: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("fgloc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
