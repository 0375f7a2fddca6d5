"""fgloc's packages import each other in one direction only.

Every module under fgloc/ and ukf_baseline/ is parsed (``ast``, nothing imported); each
module-level import of a project module becomes an edge between the *units* the modules
belong to -- a subpackage (``fgloc.flight``, ``fgloc.telemetry``, ``fgloc.vision``,
``fgloc.graph``, ``fgloc.evaluation``, ``fgloc.sim``, ``fgloc.sweep``, ``fgloc.cli``),
``ukf_baseline``, or a top-level module (``fgloc.runs``, ``fgloc.flightdata``, ...).  That
graph must have no cycle.  Imports inside functions (deliberately lazy: cv2, gtsam and
matplotlib behind CLI commands) and under ``if TYPE_CHECKING:`` are not module level.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fgloc", "ukf_baseline")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def unit_of(module: str, modules) -> str | None:
    """The unit a project module belongs to (None: not a project module)."""
    parts = module.split(".")
    if parts[0] not in PACKAGES:
        return None
    if parts[0] == "ukf_baseline" or len(parts) == 1:
        return parts[0]
    return ".".join(parts[:2])


def _module_level_imports(tree: ast.Module):
    """Import statements executed when the module is imported (not in functions, not under
    ``if TYPE_CHECKING:``)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If):
            test = node.test
            if not (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING"):
                todo += node.body
            todo += node.orelse
        elif isinstance(node, ast.Try):
            todo += node.body + node.orelse + node.finalbody + [s for h in node.handlers for s in h.body]
        elif isinstance(node, (ast.With, ast.ClassDef)):
            todo += node.body


def _imported(node, module: str, is_package: bool, modules) -> list[str]:
    """Project modules an import statement loads."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = node.module or ""
    if node.level:
        here = module.split(".") if is_package else module.split(".")[:-1]
        here = here[: len(here) - (node.level - 1)]
        base = ".".join(here + ([base] if base else []))
    out = [base]
    out += [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in modules]   # from pkg import submodule
    return out


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """{unit: units it imports at module level}."""
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        src = unit_of(name, modules)
        graph.setdefault(src, set())
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in _module_level_imports(tree):
            for target in _imported(node, name, path.name == "__init__.py", modules):
                dst = unit_of(target, modules)
                if dst is not None and dst != src and not (dst in PACKAGES and name.startswith(dst + ".")):
                    graph[src].add(dst)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as [a, b, ..., a], or None."""
    state: dict[str, int] = {}          # 1: on the current path, 2: done
    path: list[str] = []

    def visit(v):
        state[v] = 1
        path.append(v)
        for w in sorted(graph.get(v, ())):
            if state.get(w) == 1:
                return path[path.index(w):] + [w]
            if w not in state:
                found = visit(w)
                if found:
                    return found
        path.pop()
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state:
            found = visit(v)
            if found:
                return found
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_graph_sees_the_units():
    graph = import_graph(_modules())
    for unit in ("fgloc.flight", "fgloc.flightdata", "fgloc.telemetry", "fgloc.vision", "fgloc.graph",
                 "fgloc.evaluation", "fgloc.sim", "fgloc.sweep", "fgloc.cli", "fgloc.runs", "ukf_baseline"):
        assert unit in graph, unit
    assert "fgloc.flightdata" in graph["fgloc.telemetry"]       # the premise: edges are found
    assert "fgloc.telemetry" in graph["fgloc.flight"]


def test_no_import_cycle_between_packages_and_modules():
    cycle = find_cycle(import_graph(_modules()))
    assert cycle is None, "module-level import cycle: " + " -> ".join(cycle)


def test_telemetry_depends_on_the_flight_data_only():
    """fgloc.telemetry reads logs into the flight's data types; it knows nothing of the folder
    readers (which read a telemetry.tlog through it)."""
    graph = import_graph(_modules())
    assert "fgloc.flight" not in graph["fgloc.telemetry"]
