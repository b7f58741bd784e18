"""Text, enum and boolean values edited as such in the table editor, and shared axes shown and protected
(issue 15, items 1 and 4)."""

from __future__ import annotations

import pytest

from .conftest import shot, wait_ready

pytestmark = pytest.mark.browser

CAL = "browser-text"


@pytest.fixture(scope="module")
def cal(api):
    r = api.post("/api/calibrations", json={"name": CAL, "from_calibration": "paper-default", "author": "pytest"})
    assert r.status_code in (201, 409), r.text
    n = api.get(f"/api/calibrations/{CAL}").json()["head_version"]
    r = api.post(
        f"/api/calibrations/{CAL}/versions",
        json={
            "base_version": n,
            "author": "pytest",
            "message": "text values and a shared axis",
            "changes": {
                "TXT_Mode": {
                    "kind": "enum",
                    "values": "model",
                    "description": "gradient source",
                    "verbal": [{"value": 0, "text": "tables"}, {"value": 1, "text": "model"}],
                },
                "TXT_On": {"kind": "boolean", "values": False, "description": "switch"},
                "TXT_Note": {"kind": "text", "values": "first", "description": "free text"},
                "AX_Pedal": {"kind": "axis", "values": [0.0, 50.0, 100.0], "unit": "%"},
                "LNK_Curve": {
                    "kind": "curve",
                    "values": [1.0, 2.0, 3.0],
                    "x_ref": "AX_Pedal",
                    "x_axis": "com",
                    "unit_x": "%",
                    "x_label": "pedal",
                },
            },
        },
    )
    assert r.status_code == 201, r.text
    return r.json()["number"]


def _save(page, message):
    page.locator('[data-testid="save-version"]').click()
    page.fill("#save-message", message)
    page.locator('[data-testid="confirm-save"]').click()


def test_enum_boolean_and_text_are_edited_as_such(page, api, cal, artifacts):
    page.goto(f"/#/edit/{CAL}/{cal}?param=TXT_Mode")
    wait_ready(page, "edit")
    sel = page.locator('[data-testid="value-enum"]')
    assert sel.input_value() == "model"
    assert page.locator('[data-testid="table-grid"]').is_hidden()
    sel.select_option("tables")
    page.locator('a[data-param="TXT_On"]').click()
    page.locator('[data-testid="value-boolean"]').check()
    page.locator('a[data-param="TXT_Note"]').click()
    text = page.locator('[data-testid="value-text"]')
    text.fill("second, edited")
    shot(page, artifacts, "editor-text-value")
    _save(page, "text values edited in the browser")
    page.wait_for_function(f"location.hash.startsWith('#/edit/{CAL}/{cal + 1}')")
    p = api.get(f"/api/calibrations/{CAL}/versions/{cal + 1}").json()["dataset"]["parameters"]
    assert (p["TXT_Mode"]["values"], p["TXT_On"]["values"], p["TXT_Note"]["values"]) == (
        "tables",
        True,
        "second, edited",
    )
    dcm = api.get(f"/api/calibrations/{CAL}/versions/{cal + 1}/export", params={"format": "dcm"}).text
    assert 'TEXT          "tables"' in dcm and "TEXTSTRING TXT_Note" in dcm


def test_a_shared_axis_is_shown_and_not_edited_in_the_table(page, api, cal, artifacts):
    n = api.get(f"/api/calibrations/{CAL}").json()["head_version"]
    page.goto(f"/#/edit/{CAL}/{n}?param=LNK_Curve")
    wait_ready(page, "edit")
    link = page.locator('[data-testid="shared-axis-x"]')
    assert "AX_Pedal" in link.inner_text()
    x1 = page.locator('[data-testid="table-grid"] td[data-cell="x:1"]')
    assert "readonly" in x1.get_attribute("class")
    x1.click()
    page.keyboard.type("42")
    page.keyboard.press("Enter")
    assert page.locator(".toast", has_text="shared axis AX_Pedal").count() >= 1
    assert x1.inner_text().strip() == "50"
    shot(page, artifacts, "editor-shared-axis")
    # edit the axis itself: the curve follows once saved
    link.locator("a").click()
    page.locator('[data-testid="table-grid"] td[data-cell="v:1"]').click()
    page.keyboard.type("40")
    page.keyboard.press("Enter")
    _save(page, "pedal axis moved")
    page.wait_for_function(f"location.hash.startsWith('#/edit/{CAL}/{n + 1}')")
    p = api.get(f"/api/calibrations/{CAL}/versions/{n + 1}").json()["dataset"]["parameters"]
    assert p["AX_Pedal"]["values"] == [0.0, 40.0, 100.0] and p["LNK_Curve"]["x"] == [0.0, 40.0, 100.0]
