"""The ``fgloc`` command line: one module per command in this package.

Each module defines ``register(subparsers)`` which adds its sub-parser and sets
``func=run``; ``run(args) -> int`` parses nothing itself and calls one library function.
Modules are discovered automatically, so adding a command is adding a file.
User errors (:class:`~fgloc.errors.FglocError`) are printed as one line, exit status 1.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from fgloc import __version__
from fgloc.errors import FglocError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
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
