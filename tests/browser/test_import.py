"""Import in the dashboard (issue 15, item 7): upload a DCM or CDFX file onto a version, see the import report
(added, changed, skipped with the reason), the diff before saving, then save as a new version."""

from __future__ import annotations

from pathlib import Path

import pytest

from .conftest import shot, wait_hash, wait_ready

pytestmark = pytest.mark.browser

FIXTURES = Path(__file__).resolve().parents[1] / "store" / "fixtures"
CAL = "browser-import"


@pytest.fixture(scope="module")
def cal(api):
    r = api.post("/api/calibrations", json={"name": CAL, "from_calibration": "paper-default", "author": "pytest"})
    assert r.status_code in (201, 409), r.text
    return api.get(f"/api/calibrations/{CAL}").json()["head_version"]


def _open(page):
    page.goto(f"/#/calibrations/{CAL}")
    wait_ready(page, "calibrations")
    page.wait_for_selector('[data-testid="import-panel"]')
    page.locator('[data-testid="import-panel"] summary').click()


def test_upload_preview_report_diff_and_save(page, api, cal, artifacts, tmp_path):
    head = cal
    # a DCM that changes one paper-default value, adds blocks of every type, and has one the model refuses
    dcm = api.get(f"/api/calibrations/{CAL}/versions/{head}/export", params={"format": "dcm"}).text
    block = dcm[dcm.index("FESTWERT VEH_MassUnloaded_kg") :]
    block = block[: block.index("END")]
    old_line = next(ln for ln in block.splitlines() if ln.strip().startswith("WERT"))
    changed = dcm.replace(block, block.replace(old_line, "  WERT          7123.5"), 1)
    extra = (FIXTURES / "every_block.dcm").read_text(encoding="utf-8").split("KONSERVIERUNG_FORMAT 2.0", 1)[1]
    extra = extra.split("FESTWERT T_Scalar", 1)[1]
    bad = '\nFESTWERTEBLOCK_TEXT T_Texts 2\n  TEXT "a" "b"\nEND\n'
    path = tmp_path / "from_inca.dcm"
    path.write_text(changed + "\nFESTWERT T_Scalar" + extra + bad, encoding="utf-8")

    _open(page)
    page.set_input_files('[data-testid="import-file"]', str(path))
    page.locator('[data-testid="import-preview"]').click()
    summary = page.locator('[data-testid="import-summary"]')
    summary.wait_for()
    text = summary.inner_text()
    assert "1 changed" in text and "1 skipped" in text and "DCM" in text
    added = page.locator('[data-testid="import-added"]').inner_text()
    assert "T_GroupMap" in added and "T_PedalAxis" in added and "T_Text" in added
    skipped = page.locator('[data-testid="import-skipped"]').inner_text()
    assert "T_Texts" in skipped and "FESTWERTEBLOCK_TEXT" in skipped
    diff = page.locator('[data-testid="import-diff-VEH_MassUnloaded_kg"]').inner_text()
    assert "7123.5" in diff and "values" in diff
    assert api.get(f"/api/calibrations/{CAL}").json()["head_version"] == head  # nothing saved yet
    shot(page, artifacts, "import-preview", full_page=True)

    page.fill('[data-testid="import-message"]', "values from INCA")
    page.locator('[data-testid="import-save"]').click()
    wait_hash(page, f"#/calibrations/{CAL}?from={head}&to={head + 1}")
    wait_ready(page, "calibrations")
    info = api.get(f"/api/calibrations/{CAL}/versions/{head + 1}").json()
    assert info["message"] == "values from INCA"
    params = info["dataset"]["parameters"]
    assert params["VEH_MassUnloaded_kg"]["values"] == 7123.5
    assert params["T_GroupMap"]["x_ref"] == "T_PedalAxis" and params["T_Choice"]["kind"] == "enum"
    # the calibrations view now shows the diff of the saved version
    page.wait_for_selector('[data-testid="diff-param-VEH_MassUnloaded_kg"]')


def test_unreadable_file_and_implausible_import_are_explained(page, api, cal, console, tmp_path):
    console.allow(r"status of 422")  # the unreadable file is answered with 422, as it should
    _open(page)
    broken = tmp_path / "broken.cdfx"
    broken.write_text("<MSRSW><SW-SYSTEMS>", encoding="utf-8")
    page.set_input_files('[data-testid="import-file"]', str(broken))
    page.locator('[data-testid="import-preview"]').click()
    err = page.locator('[data-testid="import-output"] .errorbox')
    err.wait_for()
    assert "broken.cdfx" in err.inner_text() and "XML" in err.inner_text()
    # a shift line above its upshift partner: the preview lists the problem and saving is disabled
    head = api.get(f"/api/calibrations/{CAL}").json()["head_version"]
    dcm = api.get(f"/api/calibrations/{CAL}/versions/{head}/export", params={"format": "dcm"}).text
    start = dcm.index("KENNLINIE SHFT_Dn21_kmh")
    blk = dcm[start : dcm.index("END", start)]
    wert = [ln for ln in blk.splitlines() if ln.strip().startswith("WERT")]
    high = "\n".join("  WERT          " + " ".join("200.0" for _ in ln.split()[1:]) for ln in wert)
    bad = dcm.replace(blk, blk.replace("\n".join(wert), high), 1)
    path = tmp_path / "bad.dcm"
    path.write_text(bad, encoding="utf-8")
    page.set_input_files('[data-testid="import-file"]', str(path))
    page.locator('[data-testid="import-preview"]').click()
    probs = page.locator('[data-testid="import-problems"]')
    probs.wait_for()
    assert "SHFT_Dn21_kmh" in probs.inner_text()
    assert page.locator('[data-testid="import-save"]').is_disabled()
