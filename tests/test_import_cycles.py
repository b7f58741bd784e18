"""No import cycle between modules of ``backend`` and ``calib_store``, at any level.

``tests/test_architecture.py`` checks that the packages depend one way; a cycle between two modules of one
package, hidden behind an import inside a function, escapes that check and makes the import order decide
what works (``tcu.estimators`` → ``tcu.calibration`` → ``tcu.estimators`` once did).  Here every import
counts, module-level and inside functions alike, except those under ``if TYPE_CHECKING:`` (never run).
"""

from __future__ import annotations

import ast

from tests.test_architecture import FIRST_PARTY, MODULES, _resolve, imports_in

KNOWN_CYCLES: set[frozenset[str]] = set()
"""Cycles that are still there, each with the work that removes it; one that is gone fails the test too."""


def _runtime_imports(module: str) -> list[tuple[str, int]]:
    path = MODULES[module]
    return runtime_imports(path.read_text(encoding="utf-8"), module, is_package=path.name == "__init__.py")


def runtime_imports(source: str, module: str, *, is_package: bool = False) -> list[tuple[str, int]]:
    """``(imported name, line)`` of every import ``source`` runs (module level and in functions)."""
    tree = ast.parse(source)
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return imports_in(tree, module, is_package, frozenset(skipped))


def module_graph() -> dict[str, dict[str, int]]:
    """``{module: {imported first-party module: line}}``."""
    graph: dict[str, dict[str, int]] = {}
    for mod in MODULES:
        edges: dict[str, int] = {}
        for name, line in _runtime_imports(mod):
            target = _resolve(name)
            if target.split(".")[0] in FIRST_PARTY and target in MODULES and target != mod:
                edges.setdefault(target, line)
        graph[mod] = edges
    return graph


def strongly_connected(graph: dict[str, dict[str, int]]) -> list[frozenset[str]]:
    """The groups of modules that import each other (Tarjan's algorithm, iterative); groups of one left out."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[frozenset[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph[root]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(graph.get(child, {}))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group = set()
                while True:
                    m = stack.pop()
                    on_stack.discard(m)
                    group.add(m)
                    if m == node:
                        break
                if len(group) > 1:
                    out.append(frozenset(group))
    return out


def _describe(group: frozenset[str], graph: dict[str, dict[str, int]]) -> str:
    return "; ".join(f"{a}:{graph[a][b]} → {b}" for a in sorted(group) for b in sorted(graph[a]) if b in group)


def test_no_module_imports_itself_back():
    graph = module_graph()
    cycles = strongly_connected(graph)
    new = [g for g in cycles if g not in KNOWN_CYCLES]
    assert not new, "import cycles: " + " | ".join(_describe(g, graph) for g in new)
    gone = KNOWN_CYCLES - set(cycles)
    assert not gone, f"no longer a cycle, remove it from KNOWN_CYCLES: {[sorted(g) for g in gone]}"


def test_the_check_sees_a_cycle_hidden_in_a_function():
    graph = {"a": {"b": 1}, "b": {"c": 2}, "c": {"a": 9}, "d": {"a": 1}}
    assert strongly_connected(graph) == [frozenset({"a", "b", "c"})]
    src = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import calib_store.store\ndef f():\n    import backend.sim\n"
    assert runtime_imports(src, "calib_store.x") == [("typing.TYPE_CHECKING", 1), ("backend.sim", 5)]
    assert runtime_imports("from . import y\n", "calib_store.x") == [("calib_store.y", 1)]
