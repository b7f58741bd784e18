"""Every third-party module the shipped packages import is a declared run-time dependency.

A user install (`pip install .`) gets only ``[project.dependencies]``; a module that is present only through
the ``test`` extra (as ``httpx`` once was) works in every developer's environment and fails on a user's
first ``shiftcal serve``.  This walks every import of ``backend`` and ``calib_store`` (module level and
inside functions) and maps it to its distribution with the installed metadata.
"""

from __future__ import annotations

import ast
import importlib.metadata as md
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ("backend", "calib_store")
# imported only behind the optional extra that declares them (PostgreSQL: the `postgres` extra)
OPTIONAL_EXTRAS = ("postgres",)


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_name(req: str) -> str:
    return _norm(re.split(r"[\s\[<>=!~;]", req.strip(), maxsplit=1)[0])


def _declared() -> tuple[set[str], set[str]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    runtime = {_requirement_name(r) for r in project["dependencies"]}
    optional = {_requirement_name(r) for e in OPTIONAL_EXTRAS for r in project["optional-dependencies"][e]}
    return runtime, optional


def _imported_top_modules() -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for pkg in SHIPPED:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for n in names:
                    top = n.split(".")[0]
                    found.setdefault(top, []).append(f"{path.relative_to(ROOT)}:{node.lineno}")
    return found


def _distribution_requires(dist: str) -> set[str]:
    """The distributions ``dist`` requires, recursively (its own run-time requirements, no extras)."""
    seen: set[str] = set()
    todo = [dist]
    while todo:
        d = todo.pop()
        if d in seen:
            continue
        seen.add(d)
        try:
            reqs = md.requires(d) or []
        except md.PackageNotFoundError:
            continue
        todo += [_requirement_name(r) for r in reqs if "extra ==" not in r]
    return seen


def test_every_third_party_import_is_a_declared_runtime_dependency():
    runtime, optional = _declared()
    # what a user install brings: the declared packages and what they require in turn (uvicorn[standard] etc.)
    provided: set[str] = set()
    for d in runtime:
        provided |= _distribution_requires(d)
    # uvicorn[standard]'s extra packages are installed too
    for d in runtime:
        if d == "uvicorn":
            provided |= {_requirement_name(r) for r in (md.requires("uvicorn") or []) if "standard" in r}
    mod_to_dist = {k: [_norm(d) for d in v] for k, v in md.packages_distributions().items()}
    missing: list[str] = []
    for top, where in sorted(_imported_top_modules().items()):
        if top in SHIPPED or top in sys.stdlib_module_names or top == "__future__":
            continue
        dists = mod_to_dist.get(top)
        if not dists:
            missing.append(f"{top} (no installed distribution provides it) at {where[0]}")
            continue
        if not any(d in runtime or d in provided or d in optional for d in dists):
            missing.append(f"{top} (distribution {dists[0]}) at {', '.join(where[:3])}")
    assert not missing, "imported by the shipped code but not a run-time dependency:\n" + "\n".join(missing)


def test_the_check_sees_a_test_only_package():
    """The check is not vacuous: pytest (test extra only) would be reported if the shipped code imported it."""
    runtime, _ = _declared()
    assert "pytest" not in runtime
    assert "pytest" not in {d for r in runtime for d in _distribution_requires(r)}
    assert "httpx" in runtime  # imported by backend/services/oidc.py at module level
