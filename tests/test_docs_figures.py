"""The docs' figures that can drift, and the docs' references.

- docs/RESULTS.md: its generated blocks (``<!-- results:NAME -->`` … ``<!-- /results:NAME -->``) are what
  ``bench/results_table.py`` computes from the simulator now, at the precision printed. A change that moves a
  figure fails here until the page is rewritten with ``python bench/results_table.py --write``.
- README.md: no test counts (they go stale) and the walk-through's edit does what the README says it does.
- README.md and docs/*.md: relative links lead to a file and, with ``#anchor``, to a heading of it; every
  repository path named in backticks exists; docs/API.md names exactly the routes the app serves.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from bench import results_table

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


@pytest.fixture(scope="module")
def results_page() -> str:
    return results_table.RESULTS_MD.read_text(encoding="utf-8")


def _check_block(page: str, name: str) -> None:
    on_page = results_table.block_in(page, name)
    computed = results_table.BLOCKS[name]()
    assert on_page == computed, (
        f"docs/RESULTS.md: the '{name}' figures differ from the simulator's. If the change is meant, rewrite them "
        f"with `python bench/results_table.py --write --only {name}` and say so in the commit.\n"
        + results_table.diff(name, on_page, computed)
    )


@pytest.mark.parametrize("name", ["paper", "drivers", "energy"])
def test_results_block_is_what_the_simulator_gives(results_page, name):
    _check_block(results_page, name)


@pytest.mark.slow
def test_estimation_block_is_what_the_bench_gives(results_page):
    _check_block(results_page, "estimation")


def test_every_block_of_the_script_is_on_the_page(results_page):
    for name in results_table.BLOCKS:
        results_table.block_in(results_page, name)  # ValueError names the missing markers


def test_a_stale_figure_is_caught(results_page):
    """The check compares text: one digit changed on the page is a difference (the test above would fail)."""
    block = results_table.block_in(results_page, "paper")
    stale = re.sub(r"\d", lambda m: str((int(m.group()) + 1) % 10), block, count=1)
    assert stale != block
    assert results_table.diff("paper", stale, block)


# ------------------------------------------------------------------------------------------------------ README


def test_the_readme_states_no_test_counts():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    found = re.findall(r"\b\d[\d,]*\s+(?:tests|of them in Chromium)\b", text)
    assert not found, f"README.md states test counts, which go stale: {found}"


def test_the_walkthroughs_edit_holds_first_gear_on_the_hill():
    """README, 'Your first calibration': the raised 1→2 curve it posts stops the baseline's hunting on the hill."""
    from backend.sim import simulate
    from backend.tcu.defaults import paper_default_dataset

    text = (REPO / "README.md").read_text(encoding="utf-8")
    m = re.search(r'"SHFT_Up12_kmh":\s*\{"values":\s*(\[[^\]]*\])\}', text)
    assert m, "README.md: the walk-through's edit of SHFT_Up12_kmh was not found"
    values = json.loads(m.group(1))
    before = simulate("hill-10deg", strategy="baseline", mass_kg=22_000.0).metrics
    assert before["hunting_count"] > 0, "paper-default no longer hunts on hill-10deg: the walk-through shows nothing"
    ds = paper_default_dataset().model_copy(deep=True)
    assert len(values) == len(ds.parameters["SHFT_Up12_kmh"].values)
    ds.parameters["SHFT_Up12_kmh"].values = values
    after = simulate("hill-10deg", strategy="baseline", mass_kg=22_000.0, calibration=ds)
    assert after.metrics["hunting_count"] == 0
    assert all(s["to_gear"] > s["from_gear"] for s in after.summary["shifts"]), after.summary["shifts"]


# ------------------------------------------------------------------------------------------------- references


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+?)\s*$", text, flags=re.M)}


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_relative_links_lead_somewhere(doc):
    text = doc.read_text(encoding="utf-8")
    bad = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target) or target.startswith("/"):
            continue  # a URL, or a route of a running server
        file_part, _, anchor = target.partition("#")
        path = (doc.parent / file_part).resolve() if file_part else doc
        if not path.exists():
            bad.append(f"{target}: no such file")
        elif anchor and path.suffix == ".md" and anchor not in _anchors(path):
            bad.append(f"{target}: no heading with that anchor in {path.name}")
    assert not bad, f"{doc.relative_to(REPO)}: " + "; ".join(bad)


PATH_IN_BACKTICKS = re.compile(r"`((?:backend|calib_store|frontend|bench|tests|docs|\.ci)/[^`\s]*)`")


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_named_files_exist(doc):
    missing = []
    for token in PATH_IN_BACKTICKS.findall(doc.read_text(encoding="utf-8")):
        token = token.split("::")[0].rstrip(".,;:")
        if any(ch in token for ch in "*<>…"):
            continue  # a pattern, not a file
        braces = re.match(r"(.*)\{([^}]*)\}(.*)", token)  # backend/truck/{vehicle,motor}.py
        names = [braces.group(1) + x + braces.group(3) for x in braces.group(2).split(",")] if braces else [token]
        missing += [n for n in names if not (REPO / n).exists()]
    assert not missing, f"{doc.relative_to(REPO)} names files that do not exist: {missing}"


ROUTE = re.compile(r"`((?:GET|POST|PUT|PATCH|DELETE)(?:\|(?:GET|POST|PUT|PATCH|DELETE))*) (/api/[^`?\s]*)")


def _routes_named(text: str) -> set[tuple[str, str]]:
    return {
        (method, re.sub(r"\{[^}]+\}", "{}", path))
        for methods, path in ROUTE.findall(text)
        for method in methods.split("|")
    }


def test_the_docs_name_only_routes_the_app_serves_and_the_api_page_all_of_them():
    from backend.main import app

    served = {
        (method.upper(), re.sub(r"\{[^}]+\}", "{}", path))
        for path, ops in app.openapi()["paths"].items()
        for method in ops
    }
    for doc in DOCS:
        unknown = _routes_named(doc.read_text(encoding="utf-8")) - served
        assert not unknown, f"{doc.relative_to(REPO)} names routes the app does not serve: {sorted(unknown)}"
    missing = served - _routes_named((REPO / "docs" / "API.md").read_text(encoding="utf-8"))
    assert not missing, f"docs/API.md does not describe: {sorted(missing)}"


def test_the_estimation_pages_parameter_defaults_are_paper_defaults():
    """docs/ESTIMATION.md, "Calibration parameters": each default in the table is paper-default's."""
    from backend.tcu.defaults import paper_default_dataset

    params = paper_default_dataset().parameters
    text = (REPO / "docs" / "ESTIMATION.md").read_text(encoding="utf-8")
    table = text.split("## Calibration parameters", 1)[1]
    checked = 0
    for names, defaults in re.findall(r"^\| (`[A-Z]{4}_[^|]*) \| ([^|]*) \|", table, flags=re.M):
        names = re.findall(r"`([A-Z]{4}_\w+)`", names)
        values = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", defaults.replace(",", ""))]
        assert len(names) == len(values), f"docs/ESTIMATION.md: {names} against {defaults!r}"
        for name, value in zip(names, values, strict=True):
            assert name in params, f"docs/ESTIMATION.md names {name}, which paper-default does not have"
            assert float(params[name].values) == value, (
                f"docs/ESTIMATION.md: {name} = {value}, paper-default has {params[name].values}"
            )
            checked += 1
    assert checked >= 20
