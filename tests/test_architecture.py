"""The "must not" column of docs/ARCHITECTURE.md, checked through the imports.

The table is read from the document; every clause of its "must not" column is either checked here (through
the import graph of ``backend`` and ``calib_store``, walked with ``ast``: module-level and function-level
imports alike) or named in ``NOT_AN_IMPORT_RULE`` with the reason it is not — so a clause added to the
document without a check fails this test.  Known exceptions are listed with the work that removes them; an
exception that is no longer needed fails too, so the lists only shrink.
"""

from __future__ import annotations

import ast
import re
from collections import deque
from itertools import pairwise
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ARCHITECTURE = REPO / "docs" / "ARCHITECTURE.md"
FIRST_PARTY = ("backend", "calib_store")

DATABASE = {"sqlmodel", "sqlalchemy", "sqlite3", "psycopg", "psycopg2", "asyncpg"}
WEB = {"fastapi", "starlette"}
COMPUTATION = {"numpy", "numba", "scipy", "skfuzzy"}

# routers that still hold storage or computation (issue 13: SQL moves into calib_store, trace resampling
# into the services); (module, imported name)
ROUTER_EXCEPTIONS = {
    ("backend.api.health", "sqlalchemy.text"),
    ("backend.api.comparisons", "numpy"),
}

SESSION_TYPES = {"sqlmodel.Session", "sqlalchemy.engine.Engine", "sqlalchemy.orm.Session"}
HTTP_ERRORS = {"fastapi.HTTPException", "fastapi.exceptions.HTTPException", "starlette.exceptions"}

NOT_AN_IMPORT_RULE = {
    "map errors to statuses": "routers raise HTTPException for their own request parsing (a bad query "
    "string); domain errors are mapped in one table, backend/app/errors.py, and the services cannot raise "
    "HTTPException (checked above), so no router can receive one to map",
    "let the TCU side read the true mass or gradient": "a data-flow rule inside the compiled loop: the TCU's "
    "inputs are the sensor records (TcuMeasurement), see tests/sim/test_sensors_and_reproducibility.py",
    "read the TCU's calibration": "a data-flow rule inside the compiled loop: it reads the calibration only as "
    "its powertrain (the drive's data) and hands it whole to tcu_step, checked with ast in "
    "tests/tcu/test_controller.py",
    "read the plant's state other than through `TcuSignals`": "a data-flow rule: tcu_step's only inputs are "
    "its state, the calibration and the signals; tests/tcu/test_controller.py runs it alone and replays it",
}


# ---------------------------------------------------------------------------------------------- the table


def must_not_table() -> dict[str, str]:
    """``{package: must-not cell}`` of the "Who owns what" table (package as written, e.g. ``backend/tcu/``)."""
    rows, in_table = {}, False
    for line in ARCHITECTURE.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")] if line.startswith("|") else None
        if cells and [c.lower() for c in cells] == ["package", "owns", "must not"]:
            in_table = True
        elif in_table and cells and not set(line) <= set("|- "):
            rows[cells[0].strip("`")] = cells[2]
        elif in_table and not cells:
            break
    return rows


def test_the_table_is_there_and_names_the_packages():
    rows = must_not_table()
    assert {"calib_store/", "backend/tcu/", "backend/sim/", "backend/truck/", "backend/api/", "frontend/"} <= set(
        rows
    ), rows


# ----------------------------------------------------------------------------------------- import graph


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _sources() -> dict[str, Path]:
    return {_module_name(p): p for top in FIRST_PARTY for p in sorted((REPO / top).rglob("*.py"))}


MODULES = _sources()


def _imports(module: str, path: Path) -> list[tuple[str, int]]:
    """``(imported name, line)``: ``from a import b`` gives ``a.b`` (a module, or a name in ``a``)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([node.module] if node.module else []))
            out += [(f"{base}.{a.name}", node.lineno) for a in node.names]
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            out.append((node.args[0].value, node.lineno))
    return out


IMPORTS = {mod: _imports(mod, path) for mod, path in MODULES.items()}


def _resolve(name: str) -> str:
    """A first-party name to the module it loads (``backend.sim.simulate`` → ``backend.sim``); others as is."""
    if name.split(".")[0] not in FIRST_PARTY:
        return name
    while name not in MODULES and "." in name:
        name = name.rpartition(".")[0]
    return name


def _graph() -> dict[str, list[tuple[str, str, int]]]:
    """``{module: [(loaded module or third-party name, name as written, line)]}``, parent packages included
    (importing ``a.b.c`` runs ``a/__init__`` and ``a/b/__init__``)."""
    graph = {}
    for mod in MODULES:
        edges = []
        for name, line in IMPORTS[mod]:
            target = _resolve(name)
            edges.append((target, name, line))
            parts = target.split(".")
            if parts[0] in FIRST_PARTY:
                edges += [
                    (".".join(parts[:k]), name, line) for k in range(1, len(parts)) if ".".join(parts[:k]) in MODULES
                ]
        graph[mod] = edges
    return graph


GRAPH = _graph()


def _reach(start: str, forbidden: set[str]) -> list[str]:
    """Import chains from ``start`` to a third-party top-level name in ``forbidden`` (through first-party
    modules), one chain per forbidden name reached, e.g. ``a.b:12 → c.d:3 → sqlmodel``."""
    seen, queue, found = {start: None}, deque([start]), {}
    while queue:
        mod = queue.popleft()
        for target, _name, line in GRAPH.get(mod, []):
            top = target.split(".")[0]
            if top in forbidden and top not in found:
                chain, m = [f"{mod}:{line}", top], mod
                while seen[m] is not None:
                    m, ln = seen[m]
                    chain.insert(0, f"{m}:{ln}")
                found[top] = " → ".join(chain)
            if top in FIRST_PARTY and target not in seen:
                seen[target] = (mod, line)
                queue.append(target)
    return list(found.values())


def _modules_of(package: str) -> list[str]:
    prefix = package.rstrip("/").replace("/", ".")
    return [m for m in MODULES if m == prefix or m.startswith(prefix + ".")]


# ----------------------------------------------------------------------------------------------- checks


def _no_reach(package: str, forbidden: set[str]) -> list[str]:
    return [chain for mod in _modules_of(package) for chain in _reach(mod, forbidden)]


def _no_direct(package: str, forbidden: set[str], allowed: set[str] = frozenset()) -> list[str]:
    out = []
    for mod in _modules_of(package):
        for _target, name, line in GRAPH[mod]:
            hit = any(name == f or name.startswith(f + ".") for f in forbidden)
            if hit and name not in allowed and (mod, name) not in ROUTER_EXCEPTIONS:
                out.append(f"{mod}:{line} imports {name}")
    return out


def _no_first_party(package: str, forbidden: set[str]) -> list[str]:
    """Import chains from the modules of ``package`` into a first-party package in ``forbidden``
    (``backend.sim``), through any first-party modules, e.g. ``backend.truck.a:3 → backend.x:5 → backend.sim``."""
    out = []
    for start in _modules_of(package):
        seen, queue = {start: None}, deque([start])
        while queue:
            mod = queue.popleft()
            for target, _name, line in GRAPH.get(mod, []):
                if target.split(".")[0] not in FIRST_PARTY or target in seen:
                    continue
                seen[target] = (mod, line)
                if any(target == f or target.startswith(f + ".") for f in forbidden):
                    chain, m = [target], target
                    while seen[m] is not None:
                        m, ln = seen[m]
                        chain.insert(0, f"{m}:{ln}")
                    out.append(" → ".join(chain))
                else:
                    queue.append(target)
    return out


URL_USE = re.compile(
    r"""(?:\bimport\s[^;'"]*?from\s*|\bimport\s*\(\s*|\bsrc\s*=\s*|\bhref\s*=\s*|\burl\(\s*|"""
    r"""\bfetch\(\s*|@import\s+)['"]?(?:https?:)?//""",
    re.IGNORECASE,
)


def _no_internet(package: str) -> list[str]:
    out = []
    for path in sorted((REPO / package).rglob("*")):
        if path.suffix in {".js", ".mjs", ".html", ".css"}:
            for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if URL_USE.search(line):
                    out.append(f"{path.relative_to(REPO)}:{k}: {line.strip()[:100]}")
    return out


#: clause of the "must not" column → check(package) returning the violations; longest phrases first
CLAUSES = {
    "import FastAPI": lambda pkg: _no_reach(pkg, WEB),
    # the numeric core depends one way: the loop (sim) calls the TCU, both read backend.truck
    "import `backend.sim` or `backend.tcu`": lambda pkg: _no_first_party(pkg, {"backend.sim", "backend.tcu"}),
    "import `backend.sim`": lambda pkg: _no_first_party(pkg, {"backend.sim"}),
    "`backend`": lambda pkg: _no_reach(pkg, {"backend"}) if not pkg.startswith("backend") else [],
    "touch a database": lambda pkg: _no_reach(pkg, DATABASE),
    "FastAPI": lambda pkg: _no_reach(pkg, WEB),
    "contain physics": lambda pkg: _no_direct(pkg, COMPUTATION | {"backend.sim.kernel"}),
    # a router takes a Session (SessionDep) but builds no query: no SQL constructs, no raw SQL
    "storage logic": lambda pkg: _no_direct(pkg, {"sqlalchemy", "sqlmodel"}, allowed={"sqlmodel.Session"}),
    "load anything from the internet": _no_internet,
    # SQL constructs (select, text, col ...) in routers or services; a Session handed on is not SQL
    "SQL": lambda pkg: _no_direct(pkg, {"sqlalchemy", "sqlmodel"}, allowed=SESSION_TYPES),
    "run SQL": lambda pkg: _no_direct(pkg, {"sqlalchemy", "sqlmodel"}, allowed=SESSION_TYPES),
    "raise `HTTPException`": lambda pkg: _no_direct(pkg, HTTP_ERRORS),
}


def _clauses(cell: str) -> list[str]:
    """The clauses of one cell; fails on text that is neither a known clause nor a connective."""
    found, rest = [], cell
    for phrase in sorted([*CLAUSES, *NOT_AN_IMPORT_RULE], key=len, reverse=True):
        if phrase in rest:
            found.append(phrase)
            rest = rest.replace(phrase, " ")
    leftover = re.sub(r"\b(or|and|nor)\b|[—–\-,;.()]", " ", rest).strip()
    assert not leftover, (
        f"docs/ARCHITECTURE.md: the must-not clause {leftover!r} ({cell!r}) has no check in "
        "tests/test_architecture.py; add one to CLAUSES (or NOT_AN_IMPORT_RULE, with the reason)"
    )
    return found


@pytest.mark.parametrize("package", sorted(must_not_table()))
def test_must_not_column_holds_through_the_imports(package):
    violations = []
    for clause in _clauses(must_not_table()[package]):
        if clause in CLAUSES:
            violations += [f"[{clause}] {v}" for v in CLAUSES[clause](package)]
    assert not violations, f"{package} must not {must_not_table()[package]!r}:\n" + "\n".join(violations)


def test_the_checks_see_a_violation():
    """The walker is not blind: it finds the known chains and reports an import's line."""
    assert any(
        c.startswith("backend.services.runner:") and c.endswith("sqlmodel")
        for c in _reach("backend.services.runner", DATABASE)
    )
    assert _reach("calib_store.store", DATABASE)
    assert not _reach("calib_store.model", DATABASE | WEB)
    assert "backend.sim" in {t for t, _, _ in GRAPH["backend.sim.autocal"]}  # function-level import seen
    assert any(c.endswith("backend.tcu.controller") for c in _no_first_party("backend.sim", {"backend.tcu"}))
    assert _no_internet("frontend") == [] and URL_USE.search('import { x } from "https://cdn.example/x.js";')
    assert URL_USE.search('<script src="//cdn.example/plotly.js">') and not URL_USE.search("fetch('/api/runs')")


def test_router_exceptions_are_still_needed():
    live = {
        (mod, name)
        for mod in MODULES
        if mod.startswith(("backend.api", "backend.services"))
        for name, _ in IMPORTS[mod]
    }
    stale = sorted(ROUTER_EXCEPTIONS - live)
    assert not stale, f"remove from ROUTER_EXCEPTIONS in tests/test_architecture.py (fixed): {stale}"


# ------------------------------------------------------------------------------------------ package cycle


def _unit(module: str) -> str:
    """The package a module belongs to for the cycle check: ``calib_store``, a subpackage or top-level module
    of ``backend`` (``backend.sim``, ``backend.main``), or ``backend`` itself (its ``__init__``)."""
    parts = module.split(".")
    return "calib_store" if parts[0] == "calib_store" else ".".join(parts[:2])


def _package_edges() -> dict[tuple[str, str], set[tuple[str, str]]]:
    """``{(from package, to package): {(module, imported module)}}`` over the imports as written."""
    edges: dict[tuple[str, str], set[tuple[str, str]]] = {}
    for mod in MODULES:
        for name, _line in IMPORTS[mod]:
            target = _resolve(name)
            if target.split(".")[0] in FIRST_PARTY and _unit(target) != _unit(mod):
                edges.setdefault((_unit(mod), _unit(target)), set()).add((mod, target))
    return edges


def test_no_package_cycle():
    """The packages depend one way only (no cycle of any length); in the numeric core the loop calls the TCU,
    and both read the truck from ``backend.truck``."""
    edges = _package_edges()
    assert ("backend.sim", "backend.tcu") in edges  # the direction that stays: the loop calls the TCU
    assert {("backend.sim", "backend.truck"), ("backend.tcu", "backend.truck")} <= set(edges)
    graph: dict[str, set[str]] = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    for start in graph:
        seen, stack = set(), [(start, (start,))]
        while stack:
            node, path = stack.pop()
            for nxt in graph.get(node, ()):
                assert nxt != start, (
                    "package cycle: "
                    + " → ".join((*path, nxt))
                    + "; "
                    + "; ".join(f"{a} → {b}: {sorted(edges[(a, b)])[:3]}" for a, b in pairwise((*path, nxt)))
                )
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, (*path, nxt)))
