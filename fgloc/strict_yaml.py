"""One YAML parser for flight files and configs: the data of a document and the line of every
key path, so that every message can name the file, the line and the key.

Only numpy-free PyYAML (``SafeLoader``: no tags, no objects).  Callers turn
:class:`YamlSyntaxError` into their own one-line error (:mod:`fgloc.flight.yamlio` for flight
files, :func:`fgloc.config.load_yaml` for configs).
"""
from __future__ import annotations

import yaml

#: Key paths deeper than this are not given lines (flight files and configs nest 2-3 levels).
MAX_DEPTH = 4


class YamlSyntaxError(ValueError):
    """Not valid YAML: ``problem`` (one line) at ``line`` (1-based, or None)."""

    def __init__(self, problem: str, line: int | None):
        super().__init__(problem)
        self.problem, self.line = problem, line


def parse(text: str) -> tuple[object, dict[tuple, int]]:
    """(data, {key path: line}) of one YAML document (``None`` for an empty one).  A key path
    is a tuple of mapping keys and sequence indices, e.g. ``("smoother", "robust", "k")``."""
    loader = None
    try:                                        # one parse: the node tree (lines), then its data
        loader = yaml.SafeLoader(text)          # (its reader already rejects bad characters)
        node = loader.get_single_node()
        data = None if node is None else loader.construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        if line is None and isinstance(getattr(exc, "position", None), int):     # ReaderError
            line = text[: exc.position].count("\n") + 1
        problem = getattr(exc, "problem", None) or getattr(exc, "reason", None) or str(exc).splitlines()[0]
        raise YamlSyntaxError(str(problem), line) from None
    except Exception as exc:  # constructor errors (bad dates, huge ints), deep nesting
        msg = repr(str(exc))
        raise YamlSyntaxError(f"{type(exc).__name__}: {msg if len(msg) <= 80 else msg[:77] + '...'}", None) from None
    finally:
        if loader is not None:
            loader.dispose()
    lines: dict[tuple, int] = {}
    try:
        _walk(node, (), set(), lines)
    except RecursionError:
        raise YamlSyntaxError("nested too deeply", None) from None
    return data, lines


def _walk(node, keys, seen, lines) -> None:
    """Record the line of every key path (to :data:`MAX_DEPTH`); a key repeated in one mapping
    is an error at any depth (PyYAML would silently keep the last one)."""
    if node is None or id(node) in seen:
        return
    seen.add(id(node))
    record = len(keys) <= MAX_DEPTH
    if isinstance(node, yaml.MappingNode):
        first: dict[str, int] = {}
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode):
                line = k.start_mark.line + 1
                if k.value in first and k.tag != "tag:yaml.org,2002:merge":
                    raise YamlSyntaxError(f"duplicate key '{k.value}' (first on line {first[k.value]}; "
                                          "YAML would keep only the last)", line)
                first[k.value] = line
                if record:
                    lines[keys + (k.value,)] = line
                _walk(v, keys + (k.value,), seen, lines)
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            if record:
                lines[keys + (i,)] = v.start_mark.line + 1
            _walk(v, keys + (i,), seen, lines)
