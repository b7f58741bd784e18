"""The "must not" column of docs/ARCHITECTURE.md, checked through the imports and the routers' code.

The table is read from the document; every clause of its "must not" column is either checked here (through
the import graph of ``backend`` and ``calib_store``, walked with ``ast``: module-level and function-level
imports alike; "map errors to statuses" through the routers' syntax trees: no router names
``HTTPException`` or catches a domain error) or named in ``NOT_AN_IMPORT_RULE`` with the reason it is
not — so a clause added to the document without a check fails this test.  Known exceptions are listed with
the work that removes them or the reason they stay; an exception that is no longer needed fails too, so the
lists only shrink.
"""

from __future__ import annotations

import ast
import builtins
import contextlib
import importlib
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
    return imports_in(ast.parse(path.read_text(encoding="utf-8"), str(path)), module, path.name == "__init__.py")


def imports_in(
    tree: ast.AST, module: str, is_package: bool, skip: frozenset[int] = frozenset()
) -> list[tuple[str, int]]:
    """The imports of ``tree`` (the source of ``module``), except the nodes whose ``id`` is in ``skip``."""
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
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


# ------------------------------------------------------------------------ errors mapped in one place

#: the modules of the domain errors; with every class of the one table (backend.app.errors.STATUS_OF)
DOMAIN_ERROR_MODULES = ("calib_store.errors", "backend.services.errors")

#: what a router may catch or raise although it could be a domain error or an HTTP error, because it is an
#: HTTP concern and maps no domain error to a status: (module, function, what as written) → why
ROUTER_ERROR_EXCEPTIONS = {
    ("backend.api.health", "_db_ok", "except Exception"): "the readiness probe: whatever `SELECT 1` raises "
    "is the answer (`database: error: <type>`, 503 `degraded`), logged; no domain error is raised in it",
}


def _domain_errors() -> set[type]:
    from backend.app.errors import STATUS_OF

    found = {cls for cls, _ in STATUS_OF}
    for name in DOMAIN_ERROR_MODULES:
        module = importlib.import_module(name)
        found |= {
            v
            for v in vars(module).values()
            if isinstance(v, type) and issubclass(v, BaseException) and v.__module__ == name
        }
    return found


def _http_error() -> type:
    from starlette.exceptions import HTTPException  # fastapi.HTTPException is a subclass

    return HTTPException


def _object(dotted: str):
    """The object a dotted name stands for (``fastapi.HTTPException``, ``calib_store.accounts.X``)."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for part in parts[k:]:
            obj = getattr(obj, part)
        return obj
    raise LookupError(dotted)


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return f"{base}.{node.attr}" if base else None
    return None


_UNRESOLVED = object()


class _ErrorUse(ast.NodeVisitor):
    """Where a module names an HTTP error or catches a domain error (``except``, ``contextlib.suppress``)."""

    def __init__(self, module: str, namespace: dict, aliases: dict[str, str]) -> None:
        self.module, self.namespace, self.aliases = module, namespace, aliases
        self.domain, self.http = _domain_errors(), _http_error()
        self.scope: list[str] = []
        self.found: list[tuple[str, str, int, str]] = []  # (function, what, line, why)

    def resolve(self, node: ast.expr):
        name = _dotted(node)
        if name is None:
            return _UNRESOLVED
        head, _, rest = name.partition(".")
        try:
            if head in self.aliases:
                return _object(self.aliases[head] + (f".{rest}" if rest else ""))
            obj = self.namespace[head] if head in self.namespace else getattr(builtins, head)
            for part in rest.split(".") if rest else []:
                obj = getattr(obj, part)
            return obj
        except (LookupError, AttributeError, ImportError):
            return _UNRESOLVED

    def _catches_domain(self, node: ast.expr | None) -> tuple[str, str] | None:
        """``(what as written, why)`` when the caught type may be a domain error."""
        if node is None:
            return "", "a bare except catches every domain error"
        for elt in node.elts if isinstance(node, ast.Tuple) else [node]:
            written = ast.unparse(elt)
            cls = self.resolve(elt)
            if not isinstance(cls, type):
                return written, "cannot tell what it catches (not an importable exception class)"
            if any(issubclass(cls, d) for d in self.domain):
                return written, f"catches the domain error {cls.__module__}.{cls.__qualname__}"
            wider = sorted(f"{d.__module__}.{d.__qualname__}" for d in self.domain if issubclass(d, cls))
            if wider:
                return written, f"catches {len(wider)} domain errors ({wider[0]}, ...)"
        return None

    def _report(self, what: str, line: int, why: str) -> None:
        self.found.append((".".join(self.scope) or "<module>", what, line, why))

    def _scoped(self, node) -> None:
        self.scope.append(node.name)
        self.generic_visit(node)
        self.scope.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = visit_ClassDef = _scoped

    def visit_ExceptHandler(self, node: ast.ExceptHandler) -> None:
        hit = self._catches_domain(node.type)
        if hit:
            what, why = hit
            self._report(f"except {what}".strip(), node.lineno, why)
        self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> None:
        if self.resolve(node.func) is contextlib.suppress:
            hit = self._catches_domain(ast.Tuple(elts=list(node.args)))
            if hit:
                self._report(f"suppress({hit[0]})", node.lineno, hit[1])
        self.generic_visit(node)

    def _names_http_error(self, node: ast.expr) -> None:
        obj = self.resolve(node)
        if isinstance(obj, type) and issubclass(obj, self.http):
            self._report(ast.unparse(node), node.lineno, "an HTTP error made in a router")

    def visit_Name(self, node: ast.Name) -> None:
        self._names_http_error(node)

    def visit_Attribute(self, node: ast.Attribute) -> None:
        self._names_http_error(node)  # the chain (fastapi.HTTPException) ...
        self.generic_visit(node)  # ... and what it is taken from (its prefixes, a call's arguments)


def _aliases(module: str, tree: ast.Module, is_package: bool) -> dict[str, str]:
    """Local name → dotted name, from every import of the module (function-level ones too)."""
    package = module if is_package else module.rpartition(".")[0]
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out[a.asname or a.name.split(".")[0]] = a.name if a.asname else a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([node.module] if node.module else []))
            for a in node.names:
                out[a.asname or a.name] = f"{base}.{a.name}"
    return out


def error_uses(module: str, source: str, namespace: dict, *, is_package: bool = False) -> list[str]:
    """Where ``source`` (module ``module``, its globals ``namespace``) names an HTTP error (imports,
    raises, builds one) or catches a domain error, less :data:`ROUTER_ERROR_EXCEPTIONS`."""
    tree = ast.parse(source)
    aliases = _aliases(module, tree, is_package)
    visitor = _ErrorUse(module, namespace, aliases)
    visitor.visit(tree)
    out = [
        f"{module}:{line} ({func}) {what}: {why}"
        for func, what, line, why in visitor.found
        if (module, func, what) not in ROUTER_ERROR_EXCEPTIONS
    ]
    http = _http_error()
    for name, dotted in aliases.items():
        with contextlib.suppress(LookupError, AttributeError, ImportError):
            obj = _object(dotted)
            if isinstance(obj, type) and issubclass(obj, http):
                out.append(f"{module}: imports {dotted} as {name}: an HTTP error made in a router")
    return out


def _maps_errors(package: str) -> list[str]:
    """The routers raise no HTTPException and catch no domain error: they let domain errors through to the
    one table, backend/app/errors.py."""
    out = []
    for mod in _modules_of(package):
        path = MODULES[mod]
        namespace = vars(importlib.import_module(mod))
        out += error_uses(mod, path.read_text(encoding="utf-8"), namespace, is_package=path.name == "__init__.py")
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
    # walked in the routers' code: no HTTPException named, no domain error caught (ROUTER_ERROR_EXCEPTIONS)
    "map errors to statuses": _maps_errors,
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


_VIOLATING_ROUTER = """
import contextlib
import fastapi
from fastapi import HTTPException as Http
from calib_store import accounts
from calib_store.errors import NotFound
from backend.services.runner import QueueFull


def _full(exc):
    return fastapi.HTTPException(503, str(exc))


def route(session):
    try:
        accounts.get_user(session, "x")
    except NotFound as exc:
        raise Http(404, str(exc)) from exc
    except (ValueError, accounts.InvalidAccount):
        pass
    except QueueFull as exc:
        raise _full(exc) from exc
    with contextlib.suppress(KeyError, NotFound):
        pass
    try:
        pass
    except:
        pass
    try:
        pass
    except ValueError:  # not a domain error: fine
        pass


def other():
    return _full(fastapi.HTTPException).args
"""


def test_the_error_check_sees_a_violation():
    """The router check is not blind: an HTTPException imported, raised or built through a helper, and a
    domain error caught (by its class, a subclass of a domain error, in a tuple, by ``suppress``, by a bare
    except) are each found, with the line; a ValueError caught is not."""
    found = "\n".join(error_uses("backend.api.example", _VIOLATING_ROUTER, {}))
    for expected in [
        "imports fastapi.HTTPException as Http",
        ":11 (_full) fastapi.HTTPException",
        ":17 (route) except NotFound: catches the domain error calib_store.errors.NotFound",
        ":18 (route) Http",
        ":19 (route) except accounts.InvalidAccount: catches the domain error calib_store.",
        ":21 (route) except QueueFull: catches the domain error backend.services.runner.QueueFull",
        ":23 (route) suppress(NotFound)",
        ":27 (route) except:",
        ":36 (other) fastapi.HTTPException",
    ]:
        assert expected in found, (expected, found)
    assert "ValueError" not in found and ":31" not in found, found
    caught_wide = error_uses("backend.api.example", "try:\n    pass\nexcept Exception:\n    pass\n", {})
    assert caught_wide and "domain errors" in caught_wide[0], caught_wide
    assert not error_uses("backend.api.example", "try:\n    pass\nexcept ValueError:\n    pass\n", {})


def test_router_error_exceptions_are_still_needed():
    """Every listed exception still occurs (else it is removed from ROUTER_ERROR_EXCEPTIONS)."""
    live = set()
    for mod in _modules_of("backend/api/"):
        tree = ast.parse(MODULES[mod].read_text(encoding="utf-8"))
        visitor = _ErrorUse(mod, vars(importlib.import_module(mod)), _aliases(mod, tree, False))
        visitor.visit(tree)
        live |= {(mod, func, what) for func, what, _line, _why in visitor.found}
    stale = sorted(set(ROUTER_ERROR_EXCEPTIONS) - live)
    assert not stale, f"remove from ROUTER_ERROR_EXCEPTIONS in tests/test_architecture.py (fixed): {stale}"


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
