"""Browser tests of the dashboard as a calibration workbench (issue 16), Chromium via Playwright against a
real uvicorn server.

One test per point of the issue: nothing lost unsaved (guard + drafts), the parameter browser, the
shift-schedule editor, large tables (virtualised grid, 3-D, diff), compare as a measurement window, fuzzy
review, sweep studies, release state.  The timings are in ``bench/ui_speed.py``, not asserted here.
Screenshots of the new views at 1600 × 1000 and 1366 × 768 land in ``tests/browser/artifacts/``.
"""

from __future__ import annotations

import math
import time
from urllib.parse import unquote

import numpy as np
import pytest

from .conftest import shot, wait_hash, wait_ready

pytestmark = pytest.mark.browser

CAL = "paper-default"
BIG = "GEST_DaccComp_mps2"
WIDE = {"width": 1600, "height": 1000}
LAPTOP = {"width": 1366, "height": 768}


def head(api, name) -> int:
    r = api.get(f"/api/calibrations/{name}")
    assert r.status_code == 200, r.text
    return r.json()["head_version"]


def params(api, name, n) -> dict:
    r = api.get(f"/api/calibrations/{name}/versions/{n}")
    assert r.status_code == 200, r.text
    return r.json()["dataset"]["parameters"]


def copy_of(api, name, src=CAL) -> str:
    r = api.post(
        "/api/calibrations", json={"name": name, "from_calibration": src, "author": "pytest", "message": "copy"}
    )
    assert r.status_code in (201, 409), r.text
    return name


def new_version(api, name, changes, message="pytest", base=None) -> int:
    r = api.post(
        f"/api/calibrations/{name}/versions",
        json={"base_version": base or head(api, name), "author": "pytest", "message": message, "changes": changes},
    )
    assert r.status_code == 201, r.text
    return r.json()["number"]


WINDOW_JS = """(g) => [...g.querySelectorAll('tr')].map((tr) => [...tr.querySelectorAll('td')]
    .map((td) => [Number(td.dataset.r), Number(td.dataset.c), td.dataset.cell || null, td.textContent]))"""


def cell(page, key, grid="table-grid"):
    return page.locator(f'[data-testid="{grid}"] td[data-cell="{key}"]')


def nav(page, view):
    page.locator(f'.mainnav a[data-nav="{view}"]').click()


@pytest.fixture(scope="module")
def big_cal(api):
    """A calibration whose gradient-compensation map is 256 × 256 (the compiled fuzzy map is 219 × 220)."""
    name = copy_of(api, "wb-big")
    p = params(api, name, head(api, name))[BIG]
    if len(p["x"]) != 256:
        x = np.linspace(p["x"][0], p["x"][-1], 256).round(3).tolist()
        y = np.linspace(p["y"][0], p["y"][-1], 256).round(5).tolist()
        gx, gy = np.meshgrid(x, y)
        vals = (0.5 * np.sin(gx / 3000.0) * np.cos(gy * 0.5)).round(6).tolist()
        new_version(api, name, {BIG: {"x": x, "y": y, "values": vals}}, "256 × 256 map")
    return name


# -------------------------------------------------------------------------------- 1. nothing lost unsaved
def test_leaving_with_edits_asks_and_the_draft_survives_a_reload(page, api, artifacts):
    name = copy_of(api, "wb-drafts")
    n = head(api, name)
    page.goto(f"/#/edit/{name}/{n}?param=SHFT_Up23_kmh")
    wait_ready(page, "edit")
    cell(page, "v:2").click()
    page.keyboard.type("33.5")
    page.keyboard.press("Enter")
    assert page.locator('[data-testid="modified-count"]').inner_text().startswith("1")
    # another tab of the dashboard: asked first; "Stay" keeps the edit on screen
    nav(page, "calibrations")
    dlg = page.locator("dialog.modal")
    dlg.wait_for()
    assert "SHFT_Up23_kmh" in dlg.inner_text()
    shot(page, artifacts, "wb-01-leave-guard-1366")
    page.locator('[data-testid="leave-stay"]').click()
    assert page.evaluate("location.hash").startswith(f"#/edit/{name}/{n}")
    assert cell(page, "v:2").inner_text() == "33.5"
    # leave, keeping the draft
    nav(page, "calibrations")
    page.locator('[data-testid="leave-keep"]').click()
    wait_ready(page, "calibrations")
    # back to the editor: the draft is offered, and restores the edit
    page.goto(f"/#/edit/{name}/{n}?param=SHFT_Up23_kmh")
    wait_ready(page, "edit")
    banner = page.locator('[data-testid="draft-banner"]')
    banner.wait_for()
    assert "SHFT_Up23_kmh" in banner.inner_text()
    page.locator('[data-testid="draft-restore"]').click()
    assert cell(page, "v:2").inner_text() == "33.5"
    assert "changed" in cell(page, "v:2").get_attribute("class")
    assert page.locator('[data-testid="modified-count"]').inner_text().startswith("1")
    # the draft survives a reload of the browser tab
    page.evaluate("window.onbeforeunload = null")
    page.wait_for_function("() => !!localStorage.getItem('shiftcal.draft.params.wb-drafts')")
    page.reload()
    wait_ready(page, "edit")
    page.locator('[data-testid="draft-banner"]').wait_for()
    shot(page, artifacts, "wb-02-draft-offered-1366")
    page.locator('[data-testid="draft-discard"]').click()
    assert page.locator('[data-testid="draft-banner"]').count() == 0
    assert page.evaluate("localStorage.getItem('shiftcal.draft.params.wb-drafts')") is None
    # nothing was saved on the server
    assert head(api, name) == n


def test_discard_and_save_clear_the_draft(page, api):
    name = copy_of(api, "wb-drafts-2")
    n = head(api, name)
    page.goto(f"/#/edit/{name}/{n}?param=SHFT_Up12_kmh")
    wait_ready(page, "edit")
    cell(page, "v:1").click()
    page.keyboard.type("12.5")
    page.keyboard.press("Enter")
    nav(page, "sweeps")
    page.locator('[data-testid="leave-discard"]').click()
    wait_ready(page, "sweeps")
    assert page.evaluate(f"localStorage.getItem('shiftcal.draft.params.{name}')") is None
    # saving removes the draft and leaves without asking
    page.goto(f"/#/edit/{name}/{n}?param=SHFT_Up12_kmh")
    wait_ready(page, "edit")
    assert page.locator('[data-testid="draft-banner"]').count() == 0
    cell(page, "v:1").click()
    page.keyboard.type("12.5")
    page.keyboard.press("Enter")
    page.locator('[data-testid="save-version"]').click()
    page.fill("#save-message", "draft test")
    page.locator('[data-testid="confirm-save"]').click()
    wait_hash(page, f"#/edit/{name}/{n + 1}?param=SHFT_Up12_kmh")
    wait_ready(page, "edit")
    assert page.evaluate(f"localStorage.getItem('shiftcal.draft.params.{name}')") is None
    assert params(api, name, n + 1)["SHFT_Up12_kmh"]["values"][1] == 12.5
    nav(page, "calibrations")
    wait_ready(page, "calibrations")
    assert page.locator("dialog.modal").count() == 0


def test_fuzzy_edits_are_guarded_and_kept_as_a_draft(page, api):
    name = copy_of(api, "wb-fuzzy-draft")
    n = head(api, name)
    page.goto(f"/#/fuzzy/{name}/{n}")
    wait_ready(page, "fuzzy")
    sel = page.locator('[data-testid="rule-1-1"]')
    old = sel.input_value()
    new = next(o for o in sel.locator("option").evaluate_all("(o) => o.map((x) => x.value)") if o != old)
    sel.select_option(new)
    nav(page, "run")
    page.locator("dialog.modal").wait_for()
    page.locator('[data-testid="leave-keep"]').click()
    wait_ready(page, "run")
    page.goto(f"/#/fuzzy/{name}/{n}")
    wait_ready(page, "fuzzy")
    page.locator('[data-testid="draft-restore"]').click()
    assert page.locator('[data-testid="rule-1-1"]').input_value() == new
    assert head(api, name) == n


# -------------------------------------------------------------------------------- 2. parameter browser
def test_parameter_browser_search_filters_scalar_list_and_value_history(page, api, artifacts):
    name = copy_of(api, "wb-browser")
    n1 = head(api, name)
    n2 = new_version(api, name, {"ADP_MinHysteresis_kmh": {"values": 2.5}}, "wider hysteresis")
    page.set_viewport_size(WIDE)
    page.goto(f"/#/edit/{name}/{n2}?param=SHFT_Up12_kmh")
    wait_ready(page, "edit")
    lst = page.locator('[data-testid="param-list"]')
    total = len(params(api, name, n2))
    # search by description and unit
    page.fill('[data-testid="param-search"]', "hysteresis")
    names = lst.locator("a[data-param]").evaluate_all("(a) => a.map((x) => x.dataset.param)")
    assert "ADP_MinHysteresis_kmh" in names and "VEH_WheelRadius_m" not in names
    page.fill('[data-testid="param-search"]', "rpm/s")
    names = lst.locator("a[data-param]").evaluate_all("(a) => a.map((x) => x.dataset.param)")
    assert names == ["AMT_SyncRate_rpmps"], names
    page.fill('[data-testid="param-search"]', "")
    # filters: kind, group; group names readable
    page.select_option('[data-testid="param-kind"]', "map")
    kinds = {
        params(api, name, n2)[x]["kind"]
        for x in lst.locator("a[data-param]").evaluate_all("(a) => a.map((x) => x.dataset.param)")
    }
    assert kinds == {"map"}
    page.select_option('[data-testid="param-kind"]', "")
    page.select_option('[data-testid="param-group"]', "AdaptiveShift")
    assert "Adaptive shift" in lst.locator(".group").first.inner_text()
    page.select_option('[data-testid="param-group"]', "")
    assert page.locator('[data-testid="param-count"]').inner_text() == f"{total} of {total}"
    # scalars: one editable list per group, with units and limits
    lst.locator('a[data-param="ADP_MinHysteresis_kmh"]').click()
    sl = page.locator('[data-testid="scalar-list"]')
    sl.wait_for()
    rows = sl.locator("tbody tr")
    assert rows.count() >= 8
    row = sl.locator('tr[data-param="ADP_MinHysteresis_kmh"]')
    assert "km/h" in row.inner_text()
    assert page.locator('[data-testid="scalar-ADP_MinHysteresis_kmh"]').input_value() == "2.5"
    hi = params(api, name, n2)["ADP_MinHysteresis_kmh"]["max"]
    page.fill('[data-testid="scalar-ADP_MinHysteresis_kmh"]', str(hi + 1))
    page.keyboard.press("Enter")
    assert "above the limit" in page.locator('[data-testid="scalar-msg-ADP_MinHysteresis_kmh"]').inner_text()
    assert page.locator('[data-testid="modified-count"]').inner_text().startswith("1")
    # "modified only" shows the edited scalar
    page.check('[data-testid="param-modified"]')
    names = lst.locator("a[data-param]").evaluate_all("(a) => a.map((x) => x.dataset.param)")
    assert names == ["ADP_MinHysteresis_kmh"]
    page.uncheck('[data-testid="param-modified"]')
    # value history: every version that set it, with its value
    page.locator('[data-testid="scalar-history-ADP_MinHysteresis_kmh"]').click()
    hist = page.locator('[data-testid="value-history"]')
    hist.locator(f'tr[data-version="{n2}"]').wait_for()
    assert "2.5" in hist.locator(f'tr[data-version="{n2}"]').inner_text()
    original = params(api, name, n1)["ADP_MinHysteresis_kmh"]["values"]
    assert f"{original:g}" in hist.locator(f'tr[data-version="{n1}"]').inner_text()
    shot(page, artifacts, "wb-03-scalars-history-1600")
    page.set_viewport_size(LAPTOP)
    page.wait_for_timeout(200)
    shot(page, artifacts, "wb-03-scalars-history-1366")
    page.evaluate("window.onbeforeunload = null")


# -------------------------------------------------------------------------------- 3. shift-schedule editor
def pixel_of(page, line, i):
    return page.evaluate(
        """([line, i]) => { const gd = document.querySelector('[data-testid="schedule-plot"]');
        const fl = gd._fullLayout; const tr = gd.data.find((t) => t.meta && t.meta.line === line);
        const box = gd.getBoundingClientRect();
        return [box.left + fl.xaxis._offset + fl.xaxis.l2p(tr.x[i]), box.top + fl.yaxis._offset + fl.yaxis.l2p(tr.y[i])]; }""",
        [line, i],
    )


def test_shift_schedule_editor_table_graph_drag_and_live_checks(page, api, artifacts):
    name = copy_of(api, "wb-schedule")
    n = head(api, name)
    p = params(api, name, n)
    page.set_viewport_size(WIDE)
    page.goto(f"/#/edit/{name}/{n}?param=__schedule")
    wait_ready(page, "edit")
    page.wait_for_selector('[data-testid="schedule-plot"][data-rendered="1"]')
    # all four lines in one table (a row per pedal breakpoint) and one graph, bands shaded
    rows = page.locator('[data-testid="schedule-table"] tbody tr')
    assert rows.count() == len(p["SHFT_Up12_kmh"]["x"])
    traces = page.evaluate("""() => document.querySelector('[data-testid="schedule-plot"]').data
        .map((t) => [t.meta && (t.meta.line || t.meta.band), t.fill || ''])""")
    assert {t[0] for t in traces if t[1] == "toself"} == {"1↔2", "2↔3"}
    assert {t[0] for t in traces if t[1] == ""} >= {"SHFT_Up12_kmh", "SHFT_Dn21_kmh", "SHFT_Up23_kmh", "SHFT_Dn32_kmh"}
    hyst = float(
        page.locator('[data-testid="schedule-table"] tbody tr').nth(2).locator('td[data-hyst="1↔2"]').inner_text()
    )
    assert hyst == pytest.approx(p["SHFT_Up12_kmh"]["values"][2] - p["SHFT_Dn21_kmh"]["values"][2], abs=1e-3)
    shot(page, artifacts, "wb-04-schedule-1600")
    # typing a downshift above its upshift is flagged at once, before any save
    bad = p["SHFT_Up12_kmh"]["values"][2] + 3
    inp = page.locator('[data-testid="sched-SHFT_Dn21_kmh-2"]')
    inp.fill(str(bad))
    inp.press("Enter")
    probs = page.locator('[data-testid="schedule-problems"]')
    probs.locator('[data-state="bad"]').wait_for()
    assert "2→1 downshift line must lie below the 1→2 upshift line" in probs.inner_text()
    assert "invalid" in page.locator('[data-testid="sched-SHFT_Dn21_kmh-2"]').get_attribute("class")
    # a band narrower than ADP_MinHysteresis_kmh is a warning
    mh = p["ADP_MinHysteresis_kmh"]["values"]
    page.locator('[data-testid="sched-SHFT_Dn21_kmh-2"]').fill(str(p["SHFT_Up12_kmh"]["values"][2] - mh / 2))
    page.locator('[data-testid="sched-SHFT_Dn21_kmh-2"]').press("Enter")
    probs.locator('[data-state="warn"]').wait_for()
    assert "hysteresis 1↔2" in probs.inner_text()
    page.locator('[data-testid="sched-SHFT_Dn21_kmh-2"]').fill(str(p["SHFT_Dn21_kmh"]["values"][2]))
    page.locator('[data-testid="sched-SHFT_Dn21_kmh-2"]').press("Enter")
    probs.locator('[data-state="ok"]').wait_for()
    # drag the 2→3 upshift point at index 3 upwards in the graph
    page.wait_for_selector('[data-testid="schedule-plot"][data-rendered="1"]')
    x0, y0 = pixel_of(page, "SHFT_Up23_kmh", 3)
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x0, y0 - 20, steps=4)
    page.mouse.move(x0, y0 - 40, steps=4)
    page.mouse.up()
    page.wait_for_function("!document.querySelector('[data-testid=\"schedule-plot\"]').dataset.dragging")
    new = float(page.locator('[data-testid="sched-SHFT_Up23_kmh-3"]').input_value())
    assert new > p["SHFT_Up23_kmh"]["values"][3] + 1.0, new
    assert "changed" in page.locator('[data-testid="sched-SHFT_Up23_kmh-3"]').get_attribute("class")
    assert page.locator('[data-testid="modified-count"]').inner_text().startswith("1")
    shot(page, artifacts, "wb-04-schedule-dragged-1600")
    page.set_viewport_size(LAPTOP)
    page.wait_for_timeout(300)
    shot(page, artifacts, "wb-04-schedule-1366")
    # save: the server takes the dragged line
    page.locator('[data-testid="save-version"]').click()
    page.fill("#save-message", "dragged 2→3")
    page.locator('[data-testid="confirm-save"]').click()
    wait_hash(page, f"#/edit/{name}/{n + 1}?param=__schedule")
    assert params(api, name, n + 1)["SHFT_Up23_kmh"]["values"][3] == pytest.approx(new)


def test_gradient_offered_in_percent_and_degrees(page, api, artifacts):
    n = head(api, CAL)
    p = params(api, CAL, n)["LVL_GradeBounds_sin"]
    page.goto(f"/#/edit/{CAL}/{n}?param=LVL_GradeBounds_sin")
    wait_ready(page, "edit")
    page.select_option('[data-testid="grade-unit"]', "deg")
    want = math.degrees(math.asin(p["values"][0]))
    assert float(cell(page, "v:0").inner_text()) == pytest.approx(want, rel=1e-4)
    assert "[°]" in page.locator('[data-testid="table-grid"] td.rowlabel').inner_text()
    page.select_option('[data-testid="grade-unit"]', "pct")
    assert float(cell(page, "v:0").inner_text()) == pytest.approx(100 * math.tan(math.asin(p["values"][0])), rel=1e-4)
    # typing 10 % stores sin(atan(0.1))
    cell(page, "v:0").click()
    page.keyboard.type("10")
    page.keyboard.press("Enter")
    stored = page.evaluate("""() => { const v = document.querySelector('[data-testid="table-grid"] td[data-cell="v:0"]').title;
        return v; }""")
    assert f"{math.sin(math.atan(0.1)):.6f}"[:7] in stored, stored
    page.select_option('[data-testid="grade-unit"]', "sin")
    page.evaluate("window.onbeforeunload = null")


# -------------------------------------------------------------------------------- 4. tables of any size
def test_large_map_is_virtualised_named_by_axis_values(page, api, big_cal, artifacts):
    n = head(api, big_cal)
    page.set_viewport_size(WIDE)
    page.goto(f"/#/edit/{big_cal}/{n}?param={BIG}")
    wait_ready(page, "edit")
    grid = page.locator('[data-testid="table-grid"]')
    assert grid.get_attribute("data-rows") == "257" and grid.get_attribute("data-cols") == "257"
    in_dom = grid.locator("td").count()
    assert 50 < in_dom < 3000, in_dom  # 66,049 cells in the table, a few hundred in the DOM
    p = params(api, big_cal, n)[BIG]
    # cells are named by their axis values (in the tooltip, when the mouse comes)
    cell(page, "v:3,5").hover()
    tip = cell(page, "v:3,5").get_attribute("title")
    assert f"{p['y'][3]:g}" in tip and f"{p['x'][5]:g}" in tip, tip
    # the cursor walks far into the map; the cell under it is in the DOM, visible, and shows the value
    cell(page, "v:0,0").click()
    for _ in range(3):
        page.keyboard.press("PageDown")
    for _ in range(30):
        page.keyboard.press("ArrowRight")
    cur = grid.locator("td.cursor")
    key = cur.get_attribute("data-cell")
    iy, ix = (int(v) for v in key[2:].split(","))
    assert ix == 30 and iy > 40, key
    assert cur.is_visible()
    assert float(cur.inner_text()) == pytest.approx(p["values"][iy][ix], rel=1e-3, abs=1e-4)
    # after the window moved cell by cell, every cell in the DOM shows its own value, rows and columns in order
    shown = grid.evaluate(WINDOW_JS)
    for row in shown:
        assert [c for _, c, _, _ in row] == sorted(c for _, c, _, _ in row)
        assert len({r for r, _, _, _ in row}) == 1
    body_rows = [row[0][0] for row in shown]
    assert body_rows == sorted(body_rows) and len(set(body_rows)) == len(body_rows)
    checked = 0
    for row in shown:
        for _, _, key, text in row:
            if key and key.startswith("v:"):
                jy, jx = (int(v) for v in key[2:].split(","))
                assert float(text) == pytest.approx(p["values"][jy][jx], rel=1e-3, abs=1e-4), key
                checked += 1
    assert checked > 50
    # typing edits the far cell
    page.keyboard.type("0.25")
    page.keyboard.press("Enter")
    assert cell(page, f"v:{iy},{ix}").inner_text() == "0.25"
    assert "changed" in cell(page, f"v:{iy},{ix}").get_attribute("class")
    shot(page, artifacts, "wb-05-big-map-1600")
    page.set_viewport_size(LAPTOP)
    page.wait_for_timeout(300)
    shot(page, artifacts, "wb-05-big-map-1366")
    # the 3-D view (Canvas 2D) draws a thinned mesh of the large map and says so
    d3 = page.locator('[data-testid="param-plot-3d"]')
    page.wait_for_function(
        """() => document.querySelector('[data-testid="param-plot-3d"]').dataset.ready === '1'""", timeout=30_000
    )
    nx, ny = (int(v) for v in d3.get_attribute("data-mesh").split("x"))
    assert 32 <= nx <= 64 and 32 <= ny <= 64 and d3.get_attribute("data-source") == "256x256"
    assert "decimated from 256 × 256" in d3.locator('[data-testid="surface-note"]').inner_text()
    page.evaluate("window.onbeforeunload = null")


def test_diff_of_a_large_map_renders_virtualised(page, api, big_cal, artifacts):
    n = head(api, big_cal)
    p = params(api, big_cal, n)[BIG]
    vals = [row[:] for row in p["values"]]
    vals[200][180] = round(vals[200][180] + 0.125, 6)
    vals[10][3] = round(vals[10][3] - 0.0625, 6)
    m = new_version(api, big_cal, {BIG: {"values": vals}}, "two cells", base=n)
    page.goto(f"/#/calibrations/{big_cal}?from={n}&to={m}")
    wait_ready(page, "calibrations")
    block = page.locator(f'[data-testid="diff-param-{BIG}"]')
    first = block.locator("td.diffcell").first
    first.wait_for()
    # opened on the first change, old → new in the cell; only the cells in view are in the DOM
    assert first.get_attribute("data-cell") == "v:10,3"
    assert "→" in first.inner_text()
    assert block.locator("td").count() < 3000
    shot(page, artifacts, "wb-06-big-diff-1366")


# -------------------------------------------------------------------------------- 5. compare
@pytest.fixture(scope="module")
def two_runs(api):
    ids = []
    for strategy in ("baseline", "adaptive"):
        r = api.post(
            "/api/simulations",
            json={"scenario": "hill-10deg", "calibration": CAL, "strategy": strategy, "mass_kg": 22000, "seed": 0},
        )
        assert r.status_code in (200, 201), r.text
        ids.append(r.json()["id"])
    return ids


def test_compare_as_a_measurement_window(page, api, two_runs, artifacts):
    a, b = two_runs
    page.goto(f"/#/compare?runs={a},{b}")
    wait_ready(page, "compare", timeout_ms=90_000)  # traces of two runs and plotly on a loaded machine
    page.wait_for_selector('[data-testid="compare-plot"][data-rendered="1"]', timeout=60_000)

    # layout fits 1366 × 768: every panel is drawn within one window height.  What the user sees is the
    # drawn SVG, not layout.height (plotly.js 4 moves a given height out of gd.layout)
    def drawn_size():
        return page.evaluate(
            """() => { const r = document.querySelector('[data-testid="compare-plot"] svg.main-svg').getBoundingClientRect();
            return { h: r.height, w: r.width }; }"""
        )

    drawn = drawn_size()
    assert 420 <= drawn["h"] <= 768
    # a narrower window: the plot follows the width and keeps its panels' height
    page.set_viewport_size({"width": 1200, "height": 768})
    page.wait_for_function(
        f"document.querySelector('[data-testid=\"compare-plot\"] svg.main-svg').getBoundingClientRect().width < {drawn['w']}"
    )
    assert drawn_size()["h"] == pytest.approx(drawn["h"], abs=1)
    page.set_viewport_size({"width": 1366, "height": 768})

    # fixed colour per run: the same in either order
    def col():
        return page.evaluate("""() => Object.fromEntries([...document.querySelectorAll('[data-testid="run-legend"] .run-chip')]
        .map((c) => [c.dataset.run, c.querySelector('.legend-swatch').style.background]))""")

    first = col()
    assert first[str(a)] != first[str(b)]
    # cursors: one click reads every signal of every run; Shift+click adds the second and Δt
    page.evaluate("window.__shiftcal.cursors.set(0, 22.0)")
    ro = page.locator('[data-testid="cursor-readout"]')
    ro.wait_for()
    cmp = api.get("/api/comparisons", params={"runs": f"{a},{b}"}).json()
    t = np.asarray(cmp["t_s"])
    i = int(np.argmin(np.abs(t - 22.0)))
    for rid in (a, b):
        shown = float(ro.locator(f'tr[data-signal="speed_kmh"] td[data-run="{rid}"]').inner_text())
        assert shown == pytest.approx(cmp["traces"][str(rid)]["speed_kmh"][i], abs=0.01)
    n_signals = ro.locator("tbody tr").count()
    assert n_signals >= 10
    page.evaluate("window.__shiftcal.cursors.set(1, 30.0)")
    assert "Δt 8 s" in page.locator('[data-testid="cursor-times"]').inner_text()
    shapes = page.evaluate(
        "document.querySelector('[data-testid=\"compare-plot\"]').layout.shapes.filter((s) => (s.name || '').startsWith('cursor')).length"
    )
    assert shapes == 2
    shot(page, artifacts, "wb-07-compare-cursors-1366")
    # metrics: labels with units; Δ against the chosen reference, coloured better/worse
    row = page.locator('[data-testid="metrics-table"] tr[data-metric="min_speed_kmh"]')
    assert "Minimum speed [km/h]" in row.inner_text()
    page.select_option('[data-testid="ref-run"]', str(b))
    wait_ready(page, "compare", timeout_ms=90_000)
    page.wait_for_selector('[data-testid="compare-plot"][data-rendered="1"]')
    assert page.locator('[data-testid="metrics-table"] thead').inner_text().count("Δ#") == 1
    assert f"Δ#{a}" in page.locator('[data-testid="metrics-table"] thead').inner_text()
    hunting = page.locator(f'[data-testid="metrics-table"] tr[data-metric="hunting_count"] td[data-delta="{a}"]')
    ma = cmp["metrics"]
    hv = {m["metric"]: m["values"] for m in ma}["hunting_count"]
    d = hv[str(a)] - hv[str(b)]
    if d:
        assert ("worse" if d > 0 else "better") in hunting.get_attribute("class")
    assert col()[str(a)] == first[str(a)]
    # the other order: the colours stay
    page.goto(f"/#/compare?runs={b},{a}")
    wait_ready(page, "compare", timeout_ms=90_000)
    assert col() == first
    # add a signal from the full channel list, then remove a panel
    page.wait_for_function("document.querySelector('[data-testid=\"add-signal\"]').dataset.loaded > 0")
    chans = api.get(f"/api/simulations/{a}/channels").json()["columns"]
    shown = set(
        page.evaluate("document.querySelector('[data-testid=\"compare-plot\"]').data.map((t) => t.meta.column)")
    )
    extra = next(c for c in chans if c not in shown and c != "t_s")
    page.select_option('[data-testid="add-signal"]', extra)
    page.locator('[data-testid="add-signal-go"]').click()
    wait_ready(page, "compare", timeout_ms=90_000)
    page.wait_for_selector('[data-testid="compare-plot"][data-rendered="1"]')
    cols = page.evaluate("document.querySelector('[data-testid=\"compare-plot\"]').data.map((t) => t.meta.column)")
    assert cols.count(extra) == 2  # one trace per run
    page.locator('[data-testid="remove-pedal"]').click()
    wait_ready(page, "compare", timeout_ms=90_000)
    page.wait_for_selector('[data-testid="compare-plot"][data-rendered="1"]')
    panels = set(
        page.evaluate("document.querySelector('[data-testid=\"compare-plot\"]').data.map((t) => t.meta.panel)")
    )
    assert "pedal" not in panels and f"sig:{extra}" in panels
    page.set_viewport_size(WIDE)
    page.wait_for_timeout(300)
    shot(page, artifacts, "wb-07-compare-1600")
    page.evaluate("localStorage.removeItem('shiftcal.comparePanels')")


def test_compare_two_versions_on_one_scenario_with_their_diff(page, api, artifacts):
    name = copy_of(api, "wb-versions")
    n1 = head(api, name)
    p = params(api, name, n1)
    n2 = new_version(
        api, name, {"SHFT_Up12_kmh": {"values": [v + 2 for v in p["SHFT_Up12_kmh"]["values"]]}}, "later 1→2"
    )
    page.goto("/#/compare")
    wait_ready(page, "compare")
    page.locator('[data-testid="compare-versions"] summary').click()
    page.select_option('[data-testid="cv-calibration"]', name)
    page.wait_for_function(f"document.querySelector('[data-testid=\"cv-to\"]').value === '{n2}'")
    page.select_option('[data-testid="cv-from"]', str(n1))
    page.select_option('[data-testid="cv-strategy"]', "baseline")
    page.fill('[data-testid="cv-mass"]', "14400")
    page.locator('[data-testid="cv-go"]').click()
    page.wait_for_function("location.hash.includes('diff=')", timeout=120_000)
    wait_ready(page, "compare")
    diff = page.locator('[data-testid="version-diff"]')
    diff.locator("li").first.wait_for()
    assert "SHFT_Up12_kmh" in diff.inner_text()
    runs = api.get("/api/simulations").json()
    mine = [r for r in runs if r["calibration"] == name]
    assert {r["version"] for r in mine} == {n1, n2}
    shot(page, artifacts, "wb-08-compare-versions-1366")


# -------------------------------------------------------------------------------- 6. fuzzy review
def test_fuzzy_diff_lists_changed_sets_and_rules(page, api, artifacts):
    name = copy_of(api, "wb-fuzzy")
    n1 = head(api, name)
    fz = api.get(f"/api/calibrations/{name}/versions/{n1}").json()["dataset"]["fuzzy"]
    fz2 = {**fz}
    mass = {**fz["mass"], "sets": [dict(s) for s in fz["mass"]["sets"]]}
    s0 = mass["sets"][1]
    s0["b"] = round(s0["b"] + (s0["c"] - s0["b"]) / 4, 3)
    fz2["mass"] = mass
    rules = [list(r) for r in fz["rules"]]
    outs = [s["name"] for s in fz["offset"]["sets"]]
    old_rule = rules[2][0]
    rules[2][0] = next(o for o in outs if o != old_rule)
    fz2["rules"] = rules
    r = api.post(
        f"/api/calibrations/{name}/versions",
        json={"base_version": n1, "author": "pytest", "message": "set and rule", "fuzzy": fz2, "changes": {}},
    )
    assert r.status_code == 201, r.text
    n2 = r.json()["number"]
    page.goto(f"/#/calibrations/{name}?from={n1}&to={n2}")
    wait_ready(page, "calibrations")
    sets = page.locator('[data-testid="diff-fuzzy-sets"]')
    sets.wait_for()
    row = sets.locator(f'tr[data-set="mass:{s0["name"]}"]')
    assert f"{s0['b']:g}" in row.inner_text()
    rule = page.locator('[data-testid="diff-fuzzy-rules"] tr[data-rule="2,0"]')
    assert old_rule in rule.inner_text() and rules[2][0] in rule.inner_text()
    shot(page, artifacts, "wb-09-fuzzy-diff-1366")
    # the fuzzy editor outlines a changed set value, as it does a changed rule
    page.goto(f"/#/fuzzy/{name}/{n2}")
    wait_ready(page, "fuzzy")
    inp = page.get_by_label(f"mass set {s0['name']} c", exact=True)
    assert "fz-changed" not in (inp.get_attribute("class") or "")
    inp.fill(str(s0["c"] + 100))
    assert "fz-changed" in inp.get_attribute("class")


# -------------------------------------------------------------------------------- 7. sweep studies
def wait_sweep(api, sid, timeout_s=240):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = api.get(f"/api/sweeps/{sid}").json()
        if st["status"] in ("done", "failed"):
            assert st["status"] == "done", st
            return st
        time.sleep(0.3)
    raise AssertionError(f"sweep {sid} did not finish")


def test_sweep_studies_list_difference_map_and_click_through(page, api, artifacts):
    name = copy_of(api, "wb-sweep")
    n1 = head(api, name)
    p = params(api, name, n1)
    n2 = new_version(
        api, name, {"SHFT_Up23_kmh": {"values": [v + 6 for v in p["SHFT_Up23_kmh"]["values"]]}}, "later 2→3"
    )
    grid = {
        "scenario": "estimator-hill",
        "calibration": name,
        "masses_kg": [9000, 18000],
        "peak_grades_deg": [4, 8],
        "strategies": ["baseline", "adaptive"],
        "seed": 1,
        "noise": True,
    }
    s1 = api.post("/api/sweeps", json=grid | {"version": n1}).json()["id"]
    s2 = api.post("/api/sweeps", json=grid | {"version": n2}).json()["id"]
    st1, st2 = wait_sweep(api, s1), wait_sweep(api, s2)
    page.set_viewport_size(WIDE)
    page.goto(f"/#/sweeps?id={s2}")
    wait_ready(page, "sweeps")
    # past sweeps: calibration, version, scenario, status
    lst = page.locator('[data-testid="sweep-list"]')
    for sid, v in ((s1, n1), (s2, n2)):
        txt = lst.locator(f'tr[data-sweep="{sid}"]').inner_text()
        assert name in txt and f"v{v}" in txt and "estimator-hill" in txt and "done" in txt
    # the form shows what ran, and the status names the calibration and version
    assert page.locator('[data-testid="sweep-scenario"]').input_value() == "estimator-hill"
    assert f"v{n2}" in page.locator('[data-testid="sweep-context"]').inner_text()
    page.wait_for_selector('[data-testid="sweep-map-adaptive"] .main-svg')
    # colour bars carry titles; the strategy panels are aligned
    title = page.evaluate("document.querySelector('[data-testid=\"sweep-map-baseline\"]').data[0].colorbar.title.text")
    assert title == "Shifts"
    tops = page.evaluate(
        "[...document.querySelectorAll('.heatmaps .plot')].map((d) => Math.round(d.getBoundingClientRect().top))"
    )
    assert len(set(tops)) == 1, tops
    # difference map against the sweep on the other version
    page.select_option('[data-testid="sweep-metric"]', "min_hill_speed_kmh")
    page.select_option('[data-testid="sweep-against"]', str(s1))
    page.wait_for_function("document.querySelector('[data-testid=\"sweep-map-diff\"]')?.data !== undefined")
    z = page.evaluate("document.querySelector('[data-testid=\"sweep-map-diff\"]').data[0].z")
    by = lambda st: {(c["strategy"], c["mass_kg"], c["peak_grade_deg"]): c["metrics"] for c in st["cells"]}  # noqa: E731
    c1, c2 = by(st1), by(st2)
    for gi, g in enumerate(grid["peak_grades_deg"]):
        for mi, m in enumerate(grid["masses_kg"]):
            want = c2[("baseline", m, g)]["min_hill_speed_kmh"] - c1[("baseline", m, g)]["min_hill_speed_kmh"]
            assert z[gi][mi] == pytest.approx(want, abs=1e-9)
    shot(page, artifacts, "wb-10-sweeps-diff-1600")
    page.set_viewport_size(LAPTOP)
    page.wait_for_timeout(300)
    shot(page, artifacts, "wb-10-sweeps-diff-1366")
    # a click on a cell runs it (every strategy) and opens it in the compare view
    page.select_option('[data-testid="sweep-metric"]', "shift_count")
    page.wait_for_selector('[data-testid="sweep-map-baseline"] .main-svg')
    page.evaluate("""() => { const gd = document.querySelector('[data-testid="sweep-map-baseline"]');
        gd.emit('plotly_click', { points: [{ x: '18000', y: '8' }] }); }""")
    page.wait_for_function("location.hash.startsWith('#/compare?runs=')", timeout=120_000)
    wait_ready(page, "compare")
    ids = unquote(page.evaluate("location.hash").split("runs=")[1].split("&")[0]).split(",")
    assert len(ids) == 2
    for rid in ids:
        run = api.get(f"/api/simulations/{rid}").json()
        want = c2[(run["strategy"], 18000.0, 8.0)]
        assert run["summary"]["metrics"]["shift_count"] == want["shift_count"]
        assert run["summary"]["metrics"]["min_speed_kmh"] == pytest.approx(want["min_speed_kmh"], abs=1e-6)
        assert run["version"] == n2


# -------------------------------------------------------------------------------- 8. release state
def test_editor_shows_release_state(page, api, artifacts):
    name = copy_of(api, "wb-release")
    n1 = head(api, name)
    n2 = new_version(api, name, {"SHFT_MinTimeInGear_s": {"values": 2.5}}, "v2")
    assert api.post(f"/api/calibrations/{name}/versions/{n1}/release").status_code == 200
    rec = api.get(f"/api/calibrations/{name}/versions/{n1}/release").json()
    page.goto(f"/#/edit/{name}/{n1}")
    wait_ready(page, "edit")
    badge = page.locator('[data-testid="release-state"]')
    assert badge.get_attribute("data-released") == "1"
    assert "released" in badge.inner_text() and rec["released_at"][:10] in badge.inner_text()
    page.goto(f"/#/edit/{name}/{n2}")
    wait_ready(page, "edit")
    badge = page.locator('[data-testid="release-state"]')
    assert badge.get_attribute("data-released") == "0"
    assert f"reference v{n1}" in badge.inner_text()
    shot(page, artifacts, "wb-11-release-state-1366")
