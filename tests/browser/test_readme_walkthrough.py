"""README, "Your first calibration in ten minutes": the dashboard steps as written, by the names the README
gives the buttons, tabs and fields (a renamed button fails here, and the README must follow).

Copy paper-default, raise the 1→2 upshift curve at 60–100 % pedal, run hill-10deg at 22 t with both
strategies, compare the runs, release the version, export it as DCM and CDFX.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from tests.browser.conftest import wait_hash, wait_ready

REPO = Path(__file__).resolve().parents[2]
NAME = "readme-hill-study"


def _readme_values() -> list[float]:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    m = re.search(r'"SHFT_Up12_kmh":\s*\{"values":\s*(\[[^\]]*\])\}', text)
    assert m, "README.md: the walk-through's edit of SHFT_Up12_kmh was not found"
    return json.loads(m.group(1))


def test_the_readme_walkthrough_in_the_dashboard(page, api, console, tmp_path):
    values = _readme_values()
    base = api.get("/api/calibrations/paper-default/versions/1").json()["dataset"]["parameters"]["SHFT_Up12_kmh"]
    changed = [i for i, (a, b) in enumerate(zip(base["values"], values, strict=True)) if a != b]
    assert changed, "the README's curve is paper-default's"

    # 2. Calibrations: copy paper-default
    page.goto("/#/calibrations")
    wait_ready(page, "calibrations")
    page.get_by_text("New calibration (copy of an existing one)").click()
    page.get_by_label("New calibration name").fill(NAME)
    page.get_by_label("Copy of").select_option("paper-default")
    page.get_by_role("button", name="Create", exact=True).click()
    wait_hash(page, f"#/calibrations/{NAME}")
    wait_ready(page, "calibrations")

    # 3. Edit v1: SHFT_Up12_kmh in the table editor, save as v2
    page.get_by_label("Edit version 1").click()
    wait_ready(page, "edit")
    page.get_by_placeholder("Search name, description, unit…").fill("SHFT_Up12_kmh")
    page.locator('[data-param="SHFT_Up12_kmh"]').click()
    for i in changed:
        page.locator(f'[data-testid="table-grid"] td[data-cell="v:{i}"]').click()
        page.keyboard.type(str(values[i]))
        page.keyboard.press("Enter")
    page.get_by_role("button", name="Save version…").click()
    page.get_by_label("Version message").fill("1->2 upshift later from 60 % pedal (README walk-through)")
    page.get_by_role("button", name="Save version", exact=True).click()
    wait_hash(page, f"#/edit/{NAME}/2?param=SHFT_Up12_kmh")
    stored = api.get(f"/api/calibrations/{NAME}/versions/2").json()["dataset"]["parameters"]["SHFT_Up12_kmh"]
    assert stored["values"] == values

    # 4. Scenarios & runs: hill-10deg, 22 t, both strategies, on v2
    page.get_by_role("link", name="Scenarios & runs").click()
    wait_ready(page, "run")
    page.get_by_text("10° hill (Fig. 14), 22 t").first.click()
    assert page.get_by_label("Mass [kg]", exact=True).input_value() == "22000"
    page.locator('[data-testid="strategy-both"]').check()
    page.get_by_label("Calibration", exact=True).select_option(NAME)
    page.wait_for_function(
        "() => [...document.querySelectorAll('[data-testid=version-select] option')].some((o) => o.value === '2')"
    )
    page.locator('[data-testid="version-select"]').select_option("2")
    page.get_by_role("button", name="▶ Launch").click()

    # 5. compare these: the two runs' shift traces
    page.get_by_role("link", name="compare these").click(timeout=120_000)
    wait_ready(page, "compare", timeout_ms=60_000)
    ids = re.search(r"runs=([\d%2C,]+)", page.evaluate("location.hash")).group(1).replace("%2C", ",")
    runs = [api.get(f"/api/simulations/{i}").json() for i in ids.split(",")]
    assert sorted(r["strategy"] for r in runs) == ["adaptive", "baseline"]
    assert all(r["calibration"] == NAME and r["version"] == 2 and r["mass_kg"] == 22_000 for r in runs)
    baseline = next(r for r in runs if r["strategy"] == "baseline")
    assert all(s["to_gear"] > s["from_gear"] for s in baseline["summary"]["shifts"]), "the baseline still hunts"
    assert page.get_by_text("Metrics", exact=True).count() >= 1

    # 6. release v2
    page.get_by_role("link", name="Calibrations", exact=True).click()
    wait_ready(page, "calibrations")
    page.goto(f"/#/calibrations/{NAME}")
    wait_ready(page, "calibrations")
    page.get_by_label("Release version 2").click()
    page.get_by_role("button", name="Release", exact=True).click()
    page.locator('[data-testid="version-row-2"] .badge.ok').wait_for()
    versions = api.get(f"/api/calibrations/{NAME}/versions").json()
    assert next(v for v in versions if v["number"] == 2)["released"] is True

    # 7. export v2 as DCM and CDFX
    for label, ext in (("DCM", "dcm"), ("CDFX", "cdfx")):
        with page.expect_download() as dl:
            page.get_by_label(f"Export {NAME} version 2 as {label}").click()
        path = tmp_path / f"v2.{ext}"
        dl.value.save_as(path)
        assert dl.value.suggested_filename == f"{NAME}_v2.{ext}"
        assert "SHFT_Up12_kmh" in path.read_text(encoding="utf-8", errors="replace")
