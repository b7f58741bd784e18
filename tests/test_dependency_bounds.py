"""Every requirement is bounded below its next major release, and the environment satisfies them.

A fresh install resolves the newest release each specifier allows.  Without an upper bound, the day a
dependency ships a new major (plotly 7.3 with plotly.js 4.4 moved the compare plot's height out of
``gd.layout``) every fresh machine installs a combination nobody tested.  These tests read the specifiers
with ``packaging`` (the parser pip uses), so a bound spelt in any PEP 440 way counts.
"""

from __future__ import annotations

import importlib.metadata as md
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]


def _requirements() -> list[tuple[str, Requirement]]:
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    out = [("build-system", Requirement(r)) for r in doc["build-system"]["requires"]]
    out += [("dependencies", Requirement(r)) for r in doc["project"]["dependencies"]]
    for extra, reqs in doc["project"]["optional-dependencies"].items():
        out += [(f"[{extra}]", Requirement(r)) for r in reqs]
    return out


def _upper_bound(req: Requirement) -> Version | None:
    """The lowest version ``req`` excludes from above (``<X``, ``==X.*`` or ``~=X.Y``), or None."""
    bounds: list[Version] = []
    for spec in req.specifier:
        v = spec.version
        if spec.operator == "<":
            bounds.append(Version(v))
        elif spec.operator == "~=":
            parts = Version(v).release[:-1]
            bounds.append(Version(".".join(map(str, (*parts[:-1], parts[-1] + 1)))))
        elif spec.operator == "==" and v.endswith(".*"):
            parts = [int(p) for p in v[:-2].split(".")]
            bounds.append(Version(".".join(map(str, (*parts[:-1], parts[-1] + 1)))))
        elif spec.operator in ("==", "==="):
            bounds.append(Version(v))
    return min(bounds) if bounds else None


def _lower_bound(req: Requirement) -> Version | None:
    lows = [Version(s.version) for s in req.specifier if s.operator in (">=", ">", "~=", "==")]
    return max(lows) if lows else None


def test_every_requirement_has_a_lower_and_an_upper_bound():
    missing = [
        f"{where}: {req}" for where, req in _requirements() if _upper_bound(req) is None or _lower_bound(req) is None
    ]
    assert not missing, f"requirements without a lower and an upper bound: {missing}"


def test_upper_bound_parser_reads_every_spelling():
    assert _upper_bound(Requirement("a>=1.2,<2")) == Version("2")
    assert _upper_bound(Requirement("a~=1.4")) == Version("2")
    assert _upper_bound(Requirement("a~=0.17.2")) == Version("0.18")
    assert _upper_bound(Requirement("a==3.*")) == Version("4")
    assert _upper_bound(Requirement("a>=1")) is None


def test_installed_versions_satisfy_the_declared_ranges():
    """What this environment resolved (printed by .ci/run too) lies in every declared range."""
    outside, absent = [], []
    for where, req in _requirements():
        if where == "[postgres]" or where == "build-system":
            continue  # postgres: the same packages as [test]; build-system: an isolated build environment
        try:
            have = md.version(req.name)
        except md.PackageNotFoundError:
            absent.append(req.name)
            continue
        if not req.specifier.contains(have, prereleases=True):
            outside.append(f"{req.name} {have} not in {req.specifier}")
    assert not outside, outside
    if absent:
        pytest.skip(f"not installed here (a user install without the [test] extra?): {sorted(absent)}")
