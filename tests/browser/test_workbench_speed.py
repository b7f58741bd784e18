"""Browser tests of the two large-table views made fast for issue 16, point 4 (Chromium via Playwright
against a real uvicorn server; the timings themselves are in ``bench/ui_speed.py``):

- the 3-D view of a map is a Canvas 2D mesh (no WebGL): a 256 × 256 map is drawn decimated, says so, reads
  the exact cell of the full grid under the mouse, turns when dragged and follows edits;
- the diff of two versions whose every cell differs shows the count and Δ summary, a heat map of Δ, a
  virtualised list of all changed cells (sortable by |Δ|, a click jumps the grid) and the virtualised grid
  with old → new also for the cells beyond the server's first page.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from .conftest import shot, wait_ready

pytestmark = pytest.mark.browser

MAP = "GEST_DaccComp_mps2"
N = 256


def _head(api, name) -> int:
    r = api.get(f"/api/calibrations/{name}")
    assert r.status_code == 200, r.text
    return r.json()["head_version"]


def _param(api, name, n) -> dict:
    r = api.get(f"/api/calibrations/{name}/versions/{n}")
    assert r.status_code == 200, r.text
    return r.json()["dataset"]["parameters"][MAP]


def _new_version(api, name, changes, base, message="pytest") -> int:
    r = api.post(
        f"/api/calibrations/{name}/versions",
        json={"base_version": base, "author": "pytest", "message": message, "changes": changes},
    )
    assert r.status_code == 201, r.text
    return r.json()["number"]


@pytest.fixture(scope="module")
def big(api):
    """(name, v1, v2): v1 has a 256 × 256 map; v2 moves cell (j, i) by (j − i/2) / 1000: up to +0.255 at
    (255, 0), down to −0.1275 at (0, 255), and not at all on the 128 cells (j, 2j)."""
    name = "speed-big"
    r = api.post("/api/calibrations", json={"name": name, "from_calibration": "paper-default", "author": "pytest"})
    assert r.status_code in (201, 409), r.text
    base = _head(api, name)
    p = _param(api, name, base)
    x = np.linspace(p["x"][0], p["x"][-1], N).round(3)
    y = np.linspace(p["y"][0], p["y"][-1], N).round(5)
    gx, gy = np.meshgrid(x, y)
    vals = (0.5 * np.sin(gx / 3000.0) * np.cos(gy * 0.5)).round(6)
    v1 = _new_version(api, name, {MAP: {"x": x.tolist(), "y": y.tolist(), "values": vals.tolist()}}, base, "256²")
    j, i = np.mgrid[0:N, 0:N]
    v2 = _new_version(api, name, {MAP: {"values": (vals + (j - i / 2) / 1000.0).round(6).tolist()}}, v1, "all cells")
    return name, v1, v2


SURFACE_READY = """() => { const d = document.querySelector('[data-testid="param-plot-3d"]');
    return !!d && d.dataset.ready === '1' && d.offsetParent !== null; }"""

# pixels of the 3-D canvas: how many differ from the panel's background, how many are reddish / bluish
PIXELS_JS = """() => { const c = document.querySelector('[data-testid="surface-canvas"]');
    const g = c.getContext('2d'); const d = g.getImageData(0, 0, c.width, c.height).data;
    const bg = [0x1b, 0x21, 0x29]; let painted = 0, red = 0, blue = 0, sum = 0;
    for (let k = 0; k < d.length; k += 4) {
      const r = d[k], gg = d[k + 1], b = d[k + 2];
      sum = (sum * 31 + r * 7 + gg * 3 + b) % 1000000007;
      if (Math.abs(r - bg[0]) + Math.abs(gg - bg[1]) + Math.abs(b - bg[2]) > 30) painted += 1;
      if (r > b + 80) red += 1; if (b > r + 80) blue += 1;
    }
    return { painted, red, blue, total: d.length / 4, hash: sum }; }"""


NUM = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def shows(text: str, v: float) -> bool:
    """Does ``text`` show the number ``v`` (as the dashboard formats it: 6–8 significant digits, or 3 in
    exponent form below 1e-3)?"""
    return any(float(t) == pytest.approx(v, rel=6e-3, abs=1e-9) for t in NUM.findall(text))


def _readout(page, fx, fy):
    """Moves the mouse to (fx, fy) of the 3-D canvas; the read-out's cell (iy, ix) and text, or None."""
    box = page.locator('[data-testid="surface-canvas"]').bounding_box()
    page.mouse.move(box["x"] + box["width"] * fx, box["y"] + box["height"] * fy)
    tip = page.locator('[data-testid="surface-readout"]')
    if tip.is_hidden():
        return None
    iy, ix = (int(v) for v in tip.get_attribute("data-cell").split(","))
    return iy, ix, tip.inner_text()


def test_3d_view_of_a_large_map_is_a_decimated_canvas_mesh_that_reads_the_full_grid(page, api, big, artifacts):
    name, v1, _ = big
    p = _param(api, name, v1)
    page.goto(f"/#/edit/{name}/{v1}?param={MAP}")
    wait_ready(page, "edit")
    page.wait_for_function(SURFACE_READY)
    d3 = page.locator('[data-testid="param-plot-3d"]')
    # 256 breakpoints → every 5th one and the last: 52 × 52, and the note says so
    assert d3.get_attribute("data-source") == "256x256" and d3.get_attribute("data-mesh") == "52x52"
    note = page.locator('[data-testid="surface-note"]').inner_text()
    assert "decimated from 256 × 256 to 52 × 52" in note and "every 5th" in note
    assert int(d3.get_attribute("data-quads")) == 51 * 51
    lo, hi = (float(v) for v in d3.get_attribute("data-zrange").split(","))
    assert lo == pytest.approx(min(map(min, p["values"]))) and hi == pytest.approx(max(map(max, p["values"])))
    # no WebGL: the canvas is a 2-D one, and it is painted in the heat scale's reds and blues
    px = page.evaluate(PIXELS_JS)
    assert px["painted"] > 0.15 * px["total"], px
    assert px["red"] > 500 and px["blue"] > 500, px
    # the read-out under the mouse names a cell of the full grid (not only the mesh's) and its stored value
    hits = [h for h in (_readout(page, fx, fy) for fx in (0.35, 0.45, 0.5, 0.55, 0.65) for fy in (0.4, 0.55, 0.7)) if h]
    assert len(hits) >= 8, hits
    assert any(ix % 5 or iy % 5 for iy, ix, _ in hits), hits  # between the mesh's breakpoints
    for iy, ix, text in hits:
        value_line = text.splitlines()[-1]
        assert shows(value_line.split("cell")[0], p["values"][iy][ix]), (iy, ix, p["values"][iy][ix], text)
        assert f"cell [{iy}, {ix}]" in text
    # the cell read out lies under the pointer: projected back to the screen it is within a cell's width
    box = page.locator('[data-testid="surface-canvas"]').bounding_box()
    for fx, fy in ((0.5, 0.55), (0.45, 0.7), (0.6, 0.4)):
        hit = _readout(page, fx, fy)
        if not hit:
            continue
        sx, sy = page.evaluate(
            """([iy, ix]) => { const sv = document.querySelector('[data-testid="param-plot-3d"]').surface;
            const [x, y, z] = sv.norm(iy, ix); const s = sv.toScreen(x, y, z); return [s[0], s[1]]; }""",
            [hit[0], hit[1]],
        )
        assert abs(sx - box["width"] * fx) < 4 and abs(sy - box["height"] * fy) < 4, (fx, fy, hit, sx, sy)
    shot(page, artifacts, "speed-3d-256-1366")
    # dragging turns the view: a new angle and a new picture
    before = page.evaluate(PIXELS_JS)["hash"]
    view0 = d3.get_attribute("data-view")
    box = page.locator('[data-testid="surface-canvas"]').bounding_box()
    page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + 10)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] * 0.5 + 90, box["y"] + 30, steps=5)
    page.mouse.up()
    page.wait_for_function(
        "(v) => document.querySelector('[data-testid=\"param-plot-3d\"]').dataset.view !== v", arg=view0
    )
    assert page.evaluate(PIXELS_JS)["hash"] != before
    shot(page, artifacts, "speed-3d-256-turned-1366")
    # double-click: back to the default view
    page.locator('[data-testid="surface-canvas"]').dblclick()
    page.wait_for_function(
        "(v) => document.querySelector('[data-testid=\"param-plot-3d\"]').dataset.view === v", arg=view0
    )
    # an edit is drawn: cell [0, 0] (a mesh corner) set to 5 raises the top of the z range to 5
    page.locator('[data-testid="table-grid"] td[data-cell="v:0,0"]').click()
    page.keyboard.type("5")
    page.keyboard.press("Enter")
    page.wait_for_function(
        "() => document.querySelector('[data-testid=\"param-plot-3d\"]').dataset.zrange.endsWith(',5')"
    )
    page.evaluate("window.onbeforeunload = null")


def test_3d_view_of_a_small_map_shows_every_breakpoint(page, api, artifacts):
    p = _param(api, "paper-default", 1)
    page.goto(f"/#/edit/paper-default/1?param={MAP}")
    wait_ready(page, "edit")
    page.wait_for_function(SURFACE_READY)
    d3 = page.locator('[data-testid="param-plot-3d"]')
    shape = f"{len(p['x'])}x{len(p['y'])}"
    assert d3.get_attribute("data-mesh") == shape and d3.get_attribute("data-source") == shape
    assert "decimated" not in page.locator('[data-testid="surface-note"]').inner_text()
    hit = None
    for fx in (0.4, 0.5, 0.6):
        hit = hit or _readout(page, fx, 0.6)
    assert hit, "no read-out over the middle of the surface"
    iy, ix, text = hit
    assert shows(text.splitlines()[-1].split("cell")[0], p["values"][iy][ix]), text
    assert shows(text.splitlines()[0], p["x"][ix]) and shows(text.splitlines()[0], p["y"][iy]), text
    shot(page, artifacts, "speed-3d-9x7-1366")


def test_diff_with_every_cell_changed_summary_heat_map_and_virtual_list(page, api, big, artifacts):
    name, v1, v2 = big
    a, b = np.asarray(_param(api, name, v1)["values"]), np.asarray(_param(api, name, v2)["values"])
    changed = np.argwhere(a != b)  # reading order
    delta = (b - a)[a != b]
    summary = api.get(f"/api/calibrations/{name}/diff", params={"from": v1, "to": v2}).json()["changed"][0]
    assert summary["cell_count"] == len(changed) == N * N - N // 2
    page.goto(f"/#/calibrations/{name}?from={v1}&to={v2}")
    wait_ready(page, "calibrations")
    block = page.locator(f'[data-testid="diff-param-{MAP}"]')
    block.locator("td.diffcell").first.wait_for()
    # the summary line: every changed cell counted, max |Δ| and mean Δ of all of them
    text = page.locator(f'[data-testid="diff-summary-{MAP}"]').inner_text()
    assert f"{len(changed):,} cells changed" in text, text
    m = re.search(r"max \|Δ\| ([-\d.e]+) · mean Δ ([-+\d.e]+)", text)
    assert m, text
    assert float(m.group(1)) == pytest.approx(np.abs(delta).max(), rel=1e-3)
    assert float(m.group(2)) == pytest.approx(delta.mean(), abs=1e-4)
    # the virtualised list: all changed cells, a few dozen rows in the DOM
    lst = page.locator('[data-testid="diff-cell-list"]')
    assert lst.get_attribute("data-count") == str(len(changed))
    rows = lst.locator(".vbody .vrow")
    rows.first.wait_for()
    assert 5 < rows.count() < 80, rows.count()
    # scrolled to the end: the last changed cell in reading order, with its old and new values
    lst.locator(".vscroll").evaluate("(s) => { s.scrollTop = s.scrollHeight; s.dispatchEvent(new Event('scroll')); }")
    jy, jx = changed[-1]
    last = lst.locator(f'.vrow[data-cell="v:{jy},{jx}"]')
    last.wait_for()
    assert shows(last.inner_text(), a[jy, jx]) and shows(last.inner_text(), b[jy, jx]), last.inner_text()
    assert rows.count() < 80
    # largest |Δ| first: the first row is the cell that moved most (late in reading order: row 255, column 0)
    page.select_option('[data-testid="diff-list-order"]', "abs")
    first = lst.locator(".vbody .vrow").first
    page.wait_for_function(
        "() => document.querySelector('[data-testid=\"diff-cell-list\"] .vbody .vrow').dataset.cell === 'v:255,0'"
    )
    k = int(np.argmax(np.abs(b - a)))
    assert divmod(k, N) == (255, 0)
    # a click jumps the grid to that cell, which shows old → new though the server listed only its first 1,000
    first.click()
    grid = block.locator('[data-testid="diff-grid"]')
    page.wait_for_function(
        """() => { const c = document.querySelector('[data-testid="diff-grid"] td.cursor');
        return !!c && c.dataset.cell === 'v:255,0'; }"""
    )
    cur = grid.locator('td[data-cell="v:255,0"]')
    assert "→" in cur.inner_text() and "diffcell" in cur.get_attribute("class")
    assert shows(cur.inner_text(), b[255, 0]) and shows(cur.inner_text(), a[255, 0]), cur.inner_text()
    assert block.locator("td").count() < 3000
    # the Δ heat map: new − old where a cell changed, blank (null) on the unchanged diagonal
    heat = page.locator(f'[data-testid="diff-heat-{MAP}"]')
    page.wait_for_function(
        '(id) => { const d = document.querySelector(`[data-testid="${id}"]`); return !!(d && d.data && d.data[0]); }',
        arg=f"diff-heat-{MAP}",
    )
    z = heat.evaluate("(d) => [d.data[0].z[255][0], d.data[0].z[10][20], d.data[0].z[3][7], d.data[0].z.length]")
    assert z[0] == pytest.approx(b[255, 0] - a[255, 0], abs=1e-9)
    assert z[1] is None
    assert z[2] == pytest.approx(b[3, 7] - a[3, 7], abs=1e-9)
    assert z[3] == N
    shot(page, artifacts, "speed-diff-every-cell-1366")
