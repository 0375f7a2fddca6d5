"""YAML configs into frozen dataclasses, strictly.

Every component declares its settings as a frozen dataclass; :func:`from_mapping` builds one
from a YAML mapping, rejecting unknown keys and wrong types with the file and key named.
:func:`config_path` finds the bundled ``configs/`` (source tree or installed copy).
"""
from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from fgloc.errors import ConfigError
from fgloc.fileio import MAX_YAML_BYTES, read_limited
from fgloc.strict_yaml import YamlSyntaxError
from fgloc.strict_yaml import parse as parse_yaml

T = TypeVar("T")


def config_dir() -> Path:
    """The folder holding the bundled YAML configs (``configs/``)."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / "configs", Path(sys.prefix) / "share" / "fgloc" / "configs"):
        if candidate.is_dir():
            return candidate
    raise ConfigError("cannot find the bundled configs/ folder (is fgloc installed?)")


def config_path(name_or_path: str | Path) -> Path:
    """A config file: an existing path as given, else a bundled config by name."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    for candidate in (config_dir() / p.name, config_dir() / f"{p.name}.yaml"):
        if candidate.is_file():
            return candidate
    raise ConfigError(f"{name_or_path}: no such config file")


#: The top-level sections a sectioned config file (``--config``) may hold: one per component
#: that reads its settings from a shared file.  Any other top-level key in such a file is an
#: error (a misspelt ``smoothr:`` would otherwise be ignored and every default used).  A
#: component adding a section adds its name here.
KNOWN_SECTIONS = ("simulation", "world", "ukf", "smoother", "detector", "pipeline", "telemetry", "plan",
                  "render", "sweep", "evaluation")


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping; any problem is a ConfigError naming the file.  Only a regular file
    (not a FIFO or a device) of at most :data:`fgloc.fileio.MAX_YAML_BYTES` is read."""
    path = Path(path)
    data_bytes = read_limited(path, MAX_YAML_BYTES, ConfigError)
    try:
        text = data_bytes.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: cannot read (not UTF-8 text: invalid byte at offset {exc.start})") from None
    try:
        data, lines = parse_yaml(text)
    except YamlSyntaxError as exc:
        where = f"{path}: line {exc.line}" if exc.line else str(path)
        raise ConfigError(f"{where}: not valid YAML ({exc.problem})") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return _with_lines(data, str(path), lines, ())


class _Mapping(dict):
    """A config file's mapping that knows the file and the line of each of its keys, so that
    :func:`from_mapping` names them in its messages (it survives ``copy.deepcopy``)."""

    path: str = ""
    line_of: dict = {}


def _with_lines(value, path: str, lines: dict, keys: tuple):
    if isinstance(value, dict):
        out = _Mapping((k, _with_lines(v, path, lines, keys + (k,))) for k, v in value.items())
        out.path = path
        out.line_of = {k: lines[keys + (k,)] for k in value if keys + (k,) in lines}
        return out
    if isinstance(value, list):
        return [_with_lines(v, path, lines, keys + (i,)) for i, v in enumerate(value)]
    return value


def _at_line(exc: ConfigError, data, key) -> ConfigError:
    """``exc`` with the line of ``key`` of ``data`` (a config file's mapping) after the file's
    name, unless the message names a line already."""
    msg = str(exc)
    line = getattr(data, "line_of", {}).get(key)
    path = getattr(data, "path", "")
    if line is None or not path or not msg.startswith(path + ": ") or msg.startswith(f"{path}: line "):
        return exc
    return ConfigError(f"{path}: line {line}: {msg[len(path) + 2:]}")


def _convert(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(value, a, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: unexpected null")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: expected one of {list(args)}, got {value!r}")
        return value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return from_mapping(tp, value, where)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected a list of {len(args)} items, got {len(value)}")
        return tuple(_convert(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return {k: _convert(v, args[1], f"{where}.{k}") for k, v in value.items()} if args else dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    return value


def from_mapping(cls: type[T], data: dict[str, Any], where: str = "config") -> T:
    """Build the frozen dataclass ``cls`` from ``data``.

    Unknown keys and wrong types raise :class:`ConfigError` naming ``where.key``; missing
    keys take the dataclass defaults (a key without a default is required).
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise _at_line(ConfigError(f"{where}: unknown key '{unknown[0]}' (expected one of: {', '.join(fields)})"),
                       data, unknown[0])
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            try:
                kwargs[name] = _convert(data[name], hints[name], f"{where}.{name}")
            except ConfigError as exc:
                raise _at_line(exc, data, name) from None
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{where}: missing key '{name}'")
    return cls(**kwargs)


def section_of(data: dict[str, Any], section: str, path: str | Path) -> dict[str, Any]:
    """The mapping under the top-level key ``section`` of a sectioned config file (``{}`` when
    absent or null: every default).  Every top-level key must be one of
    :data:`KNOWN_SECTIONS` (or ``section`` itself): an unknown one is a :class:`ConfigError`
    naming the file, the key and the closest known section."""
    import difflib

    known = tuple(KNOWN_SECTIONS) + (() if section in KNOWN_SECTIONS else (section,))
    for key in data:
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ConfigError(f"{path}: unknown section '{key}' (expected some of: {', '.join(known)}){hint}")
    value = data.get(section)
    return {} if value is None else value


def load_section(cls: type[T], path: str | Path, section: str | None = None) -> T:
    """Load ``cls`` from the YAML file ``path``: one top-level ``section`` of it (absent: every
    default; other top-level keys must be known sections, :func:`section_of`), or with
    ``section=None`` the whole file."""
    path = Path(path)
    data = load_yaml(path)
    if section is not None:
        return from_mapping(cls, section_of(data, section, path), f"{path}: {section}")
    return from_mapping(cls, data, str(path))
