"""The import architecture, read from the source with ``ast``: no import cycle between modules, and each layer
imports only what the design allows.

Every ``import`` and ``from ... import`` counts, at module level, inside functions and under ``if TYPE_CHECKING:``.
A type-only import never runs, but it is still one module knowing another: a static tool draws it as an arrow, and
an annotation that points back up the layering closes a loop as surely as an import that runs (the lower module
says what it needs with a ``typing.Protocol`` instead).
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("spgc_drone", "sim")

# The layer rules: modules under a prefix may import, from the packages on the right, only the listed prefixes.
# sim/ is the plant: it never sees the controller under test; it shares mission loading (world, obstacles, start,
# plant settings) and plain geometry (quad-X layout, quaternions) with the planner, so both read a mission alike.
# control/ and planning/ are the pure core: no MAVLink (pymavlink, the companion's link), no simulator, no logger.
PURE_CORE = {"sim": (), "pymavlink": (), "spgc_drone.companion": (), "spgc_drone.log": (), "mcap": ()}
ALLOWED = {
    "sim": {"spgc_drone": ("spgc_drone.mission", "spgc_drone.geometry")},
    "spgc_drone.control": PURE_CORE,
    "spgc_drone.planning": PURE_CORE,
}

def _module_name(path: Path) -> tuple[str, bool]:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    is_package = parts[-1] == "__init__"
    return ".".join(parts[:-1] if is_package else parts), is_package


@cache
def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            name, is_package = _module_name(path)
            out[name] = (path, is_package)
    return out


def _imported_names(module: str, path: Path, is_package: bool) -> list[str]:
    """The absolute dotted name of everything a module imports; ``from a import b`` gives ``a.b`` (a module, or
    a name in module ``a``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package
                for _ in range(node.level - 1):
                    anchor = anchor.rpartition(".")[0]
                base = f"{anchor}.{base}" if base else anchor
            names = [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        out += names
    return out


def _resolve(name: str) -> str | None:
    """The module of ours a dotted name lives in (its longest prefix that is a module), or None."""
    modules = _modules()
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


@cache
def _graph() -> dict[str, frozenset[str]]:
    graph = {}
    for module, (path, is_package) in _modules().items():
        targets = set()
        for name in _imported_names(module, path, is_package):
            target = _resolve(name)
            if target is not None and target != module:
                targets.add(target)
        graph[module] = frozenset(targets)
    return graph


def _strongly_connected(graph: dict[str, frozenset[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one module (iterative: no recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def _a_cycle(graph: dict[str, frozenset[str]], component: list[str]) -> list[str]:
    """One concrete loop through a component's first module: a -> b -> ... -> a (breadth first: the shortest)."""
    members = set(component)
    start = component[0]
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [start, *reversed(path[:-1]), start] if len(path) > 1 else [start, v, start]
                if w not in came_from:
                    came_from[w] = v
                    nxt.append(w)
        frontier = nxt
    return component


def test_the_parser_sees_the_modules_and_their_imports() -> None:
    graph = _graph()
    assert "sim.autopilot.server" in graph and "spgc_drone.companion.run" in graph
    assert "sim.autopilot.core" in graph["sim.autopilot.server"]  # a module-level import
    assert "sim.setup" in graph["spgc_drone.companion.inprocess"]  # an import inside a function
    assert "sim.autopilot.core" in graph["sim.autopilot.telemetry"]  # an import under TYPE_CHECKING


def test_type_only_imports_count(tmp_path: Path) -> None:
    """An annotation's import under ``if TYPE_CHECKING:`` is an arrow like any other, relative ones resolved."""
    path = tmp_path / "logs.py"
    path.write_text("from typing import TYPE_CHECKING\n"
                    "if TYPE_CHECKING:\n"
                    "    from sim.autopilot.server import Server\n"
                    "    from .core import Autopilot\n", encoding="utf-8")
    names = _imported_names("sim.autopilot.logs", path, is_package=False)
    assert {"sim.autopilot.server.Server", "sim.autopilot.core.Autopilot"} <= set(names)
    assert _resolve("sim.autopilot.server.Server") == "sim.autopilot.server"


def test_cycle_finder_reports_a_loop() -> None:
    graph = {"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset({"a"}), "d": frozenset({"a"})}
    assert _strongly_connected(graph) == [["a", "b", "c"]]
    assert _a_cycle(graph, ["a", "b", "c"]) == ["a", "b", "c", "a"]
    assert _strongly_connected({"a": frozenset({"b"}), "b": frozenset()}) == []


def test_no_import_cycle_between_modules() -> None:
    """No loop, type-only arrows included."""
    graph = _graph()
    loops = [" -> ".join(_a_cycle(graph, comp)) for comp in _strongly_connected(graph)]
    assert not loops, "import cycles:\n" + "\n".join(loops)


def _violations(layer: str, rules: dict[str, tuple[str, ...]]) -> list[str]:
    out = []
    for module, (path, is_package) in _modules().items():
        if module != layer and not module.startswith(layer + "."):
            continue
        for name in _imported_names(module, path, is_package):
            for guarded, allowed in rules.items():
                inside = name == guarded or name.startswith(guarded + ".")
                ok = any(name == a or name.startswith(a + ".") for a in allowed)
                if inside and not ok:
                    out.append(f"{path.relative_to(ROOT)}: imports {name}")
    return out


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_layers_import_only_what_the_design_allows(layer: str) -> None:
    bad = _violations(layer, ALLOWED[layer])
    assert not bad, f"{layer} may import from {ALLOWED[layer]} only:\n" + "\n".join(bad)


def test_layer_rule_catches_a_forbidden_arrow() -> None:
    """The rule itself: the companion imports the simulator, which sim's own rule would refuse."""
    assert _violations("spgc_drone.companion", {"sim": ()})
    assert not _violations("spgc_drone.companion", {"sim": ("sim",)})
