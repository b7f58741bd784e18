"""The compare view shows what the estimators know (issue 10, item 3): the published mass and gradient
with a ±2σ band from their 1σ columns, a "not yet known" span over the panel wherever the trace holds
NaN (from the start, and after a load change at a stop), the cursor read-out saying "not yet known"
there, and every estimation metric naming the window it counts over.

Runs: ``hill-10deg`` at 22 t adaptive (the mass is unknown until the launch has taught it) and
``delivery-stop`` (22 t unloaded to 8 t at a stop: the mass is to be confirmed again after it).
"""

from __future__ import annotations

import numpy as np
import pytest

from .conftest import shot, wait_ready

CAL = "paper-default"
PLOT = '[data-testid="compare-plot"]'


@pytest.fixture(scope="module")
def runs(api):
    """Two runs made through the API: the 10° hill at 22 t and the delivery stop with its load change."""
    ids = []
    for body in (
        {"scenario": "hill-10deg", "calibration": CAL, "strategy": "adaptive", "mass_kg": 22000.0, "seed": 0},
        {"scenario": "delivery-stop", "calibration": CAL, "strategy": "adaptive", "seed": 0},
    ):
        r = api.post("/api/simulations", json=body)
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    cmp = api.get("/api/comparisons", params={"runs": ",".join(map(str, ids))}).json()
    info = {i: api.get(f"/api/simulations/{i}").json() for i in ids}
    return ids, cmp, info


def nan_stretches(est: list) -> list[tuple[int, int]]:
    """(first, last) sample index of every stretch where the API sends no estimate (null)."""
    unknown = np.array([v is None for v in est])
    out, i = [], 0
    while i < unknown.size:
        if unknown[i]:
            j = i
            while j + 1 < unknown.size and unknown[j + 1]:
                j += 1
            out.append((i, j))
            i = j + 1
        else:
            i += 1
    return out


def open_compare(page, ids):
    page.goto(f"/#/compare?runs={','.join(map(str, ids))}")
    wait_ready(page, "compare", timeout_ms=90_000)
    page.wait_for_selector(f'{PLOT}[data-rendered="1"]', timeout=60_000)


@pytest.mark.parametrize(
    ("panel", "est", "std"),
    [("mass", "mass_est_kg", "mass_est_std_kg"), ("grade", "grade_sin_est", "grade_sin_est_std")],
)
def test_band_is_two_sigma_around_the_estimate(page, runs, panel, est, std):
    ids, cmp, _ = runs
    open_compare(page, ids)
    bands = page.evaluate(
        """(panel) => document.querySelector('[data-testid="compare-plot"]').data
        .filter((t) => t.meta && t.meta.panel === panel && t.meta.band)
        .map((t) => ({run: t.meta.run, x: t.x, y: t.y, fill: t.fill, k: t.meta.band, name: t.name, col: t.meta.column}))""",
        panel,
    )
    assert sorted(int(b["run"]) for b in bands) == sorted(ids)
    t = np.asarray(cmp["t_s"])
    for b in bands:
        assert b["fill"] == "toself" and b["k"] == 2 and "±2σ" in b["name"] and b["col"] == std
        tr = cmp["traces"][b["run"]]
        e = np.array([np.nan if v is None else v for v in tr[est]])
        s = np.array([np.nan if v is None else v for v in tr[std]])
        known = np.nonzero(np.isfinite(e) & np.isfinite(s))[0]
        assert known.size > 1000  # over 10 s of published estimate
        # the polygon: per known stretch the upper edge forwards, the lower edge backwards, null between stretches;
        # about one vertex per pixel (each vertex the envelope of its bucket of samples, starting at its time)
        x = np.array([np.nan if v is None else v for v in b["x"]])
        y = np.array([np.nan if v is None else v for v in b["y"]])
        cuts = [-1, *np.nonzero(np.isnan(x))[0].tolist(), x.size]
        polys = [(x[a + 1 : c], y[a + 1 : c]) for a, c in zip(cuts, cuts[1:], strict=False)]
        edges = []
        for px, py in polys:
            h = px.size // 2
            assert np.allclose(px[:h], px[h:][::-1]), "the lower edge runs back over the upper edge's times"
            edges.append((px[:h], py[:h], py[h:][::-1]))
        n_vertices = sum(ex.size for ex, _, _ in edges)
        assert 200 <= n_vertices <= 1500, n_vertices  # one per 2 px of the plot's width, not every sample
        per_bucket = int(np.ceil(known.size / n_vertices)) + 1
        for i in known[[known.size // 4, known.size // 2, (3 * known.size) // 4]]:
            # the bucket holding sample i: the last vertex at or before t[i]
            ex, up, lo = next(ed for ed in edges if ed[0][0] <= t[i] <= ed[0][-1])
            j = int(np.searchsorted(ex, t[i] + 1e-9) - 1)
            w = slice(max(i - per_bucket, 0), i + per_bucket + 1)
            # the band drawn there holds e ± 2σ of the sample and is no wider than e ± 2σ over its neighbours
            assert up[j] >= e[i] + 2 * s[i] - 1e-9 and lo[j] <= e[i] - 2 * s[i] + 1e-9, (t[i], up[j], lo[j], e[i], s[i])
            assert up[j] - lo[j] <= np.nanmax(e[w] + 2 * s[w]) - np.nanmin(e[w] - 2 * s[w]) + 1e-9
        # nothing of the band where the estimate is not known
        unknown_t = t[~np.isfinite(e)]
        if unknown_t.size:
            inner = [u for u in unknown_t if not np.any(np.abs(t[known] - u) < 0.011)]
            assert not np.any(np.isin(np.round(x, 6), np.round(inner, 6)))
    # zoomed in on 2 s (fewer samples than pixels) where both runs know both estimates (delivery-stop's
    # gradient is not known from its hard braking at 25.4 s on): every sample a vertex, the band exactly e ± 2σ
    page.evaluate(f"window.Plotly.relayout(document.querySelector('{PLOT}'), {{'xaxis.range': [20, 22]}})")
    zoomed = page.evaluate(
        """(panel) => document.querySelector('[data-testid="compare-plot"]').data
        .filter((t) => t.meta && t.meta.panel === panel && t.meta.band).map((t) => ({run: t.meta.run, x: t.x, y: t.y}))""",
        panel,
    )
    for b in zoomed:
        tr = cmp["traces"][b["run"]]
        x = np.array([np.nan if v is None else v for v in b["x"]])
        y = np.array([np.nan if v is None else v for v in b["y"]])
        assert x.size and np.nanmin(x) >= 19.98 and np.nanmax(x) <= 22.02, x
        for i in np.nonzero((t >= 20.0) & (t <= 22.0))[0][::37]:
            if tr[est][i] is None or tr[std][i] is None:
                assert not np.any(np.abs(x - t[i]) < 1e-9)  # no band where the estimate is not known
                continue
            at = np.nonzero(np.abs(x - t[i]) < 1e-9)[0]
            assert at.size == 2, (b["run"], t[i], at)
            hi, lo = max(y[at]), min(y[at])
            assert hi - lo == pytest.approx(4 * tr[std][i], rel=1e-9, abs=1e-12)
            assert (hi + lo) / 2 == pytest.approx(tr[est][i], rel=1e-9, abs=1e-12)


def test_not_yet_known_spans_cover_the_nan_stretches(page, runs, artifacts):
    ids, cmp, _ = runs
    open_compare(page, ids)
    layout = page.evaluate(
        f"(() => {{ const l = document.querySelector('{PLOT}').layout; return {{shapes: l.shapes, annotations: l.annotations}}; }})()"
    )
    t = np.asarray(cmp["t_s"])
    dt = float(np.median(np.diff(t)))
    for panel, est, word in (("mass", "mass_est_kg", "mass"), ("grade", "grade_sin_est", "gradient")):
        for rid in ids:
            stretches = nan_stretches(cmp["traces"][str(rid)][est])
            assert stretches and stretches[0][0] == 0, f"{est} of #{rid} should be unknown at the start"
            spans = sorted((s["x0"], s["x1"]) for s in layout["shapes"] if s.get("name") == f"unknown:{panel}:{rid}")
            assert len(spans) == len(stretches), (panel, rid, spans, stretches)
            for (x0, x1), (i0, i1) in zip(spans, stretches, strict=True):
                assert abs(x0 - t[i0]) <= dt + 1e-9 and abs(x1 - t[i1]) <= dt + 1e-9, (x0, x1, t[i0], t[i1])
        texts = [a["text"] for a in layout["annotations"] if a.get("name") == f"unknown:{panel}"]
        assert any(f"{word} not yet known" in x for x in texts), texts
    # the delivery stop: the mass is to be confirmed again after the load change, a second span
    stop = nan_stretches(cmp["traces"][str(ids[1])]["mass_est_kg"])
    assert len(stop) >= 2 and t[stop[1][0]] > 30.0, stop
    # drawn: the text shows in the page
    assert page.locator(f"{PLOT} .annotation-text", has_text="mass not yet known").count() >= 1
    assert page.locator(f"{PLOT} .annotation-text", has_text="gradient not yet known").count() >= 1
    page.locator(PLOT).scroll_into_view_if_needed()
    shot(page, artifacts, "estimate-band-compare")
    # the gradient and mass panels alone (what a reviewer looks at)
    box = page.evaluate(
        f"""(() => {{ const gd = document.querySelector('{PLOT}'); const fl = gd._fullLayout; const r = gd.getBoundingClientRect();
        const axes = Object.keys(fl).filter((k) => /^yaxis\\d*$/.test(k)).map((k) => fl[k]);
        const ids = gd.data.filter((t) => t.meta && (t.meta.panel === 'grade' || t.meta.panel === 'mass')).map((t) => t.yaxis.replace('y', 'yaxis'));
        const ax = axes.filter((a) => ids.includes(a._name));
        const top = Math.min(...ax.map((a) => a._offset)); const bottom = Math.max(...ax.map((a) => a._offset + a._length));
        return {{x: r.left, y: r.top + top - 4, width: r.width, height: bottom - top + 8}}; }})()"""
    )
    page.screenshot(path=str(artifacts / "estimate-band-panels.png"), clip=box)
    # only these two panels (the others removed), zoomed on the launch: the band and where it begins
    others = ["speed", "gear", "pedal", "motor_speed", "motor_torque", "offset", "lever"]
    page.evaluate(f"localStorage.setItem('shiftcal.comparePanels', JSON.stringify({{removed: {others}, added: []}}))")
    page.goto("/#/run")
    wait_ready(page, "run")
    open_compare(page, ids)
    page.evaluate(f"window.Plotly.relayout(document.querySelector('{PLOT}'), {{'xaxis.range': [0, 20]}})")
    page.locator(PLOT).scroll_into_view_if_needed()
    # zoomed in, the short span at the start of run a has room for its text
    (i0, i1), *_ = nan_stretches(cmp["traces"][str(ids[0])]["mass_est_kg"])
    page.wait_for_function(
        f"""() => document.querySelector('{PLOT}').layout.annotations.some((a) => a.name === 'unknown:mass'
        && a.text.startsWith('mass not yet known') && a.x < {float(t[i1])})"""
    )
    page.screenshot(path=str(artifacts / "estimate-band-two-panels-zoom.png"))
    page.evaluate("localStorage.removeItem('shiftcal.comparePanels')")


def test_cursor_readout_says_not_yet_known(page, runs, artifacts):
    ids, cmp, _ = runs
    open_compare(page, ids)
    t = np.asarray(cmp["t_s"])
    a = ids[0]
    tr = cmp["traces"][str(a)]
    (i0, i1), *_ = nan_stretches(tr["mass_est_kg"])
    t_unknown = float(t[(i0 + i1) // 2])
    page.evaluate(f"window.__shiftcal.cursors.set(0, {t_unknown})")
    ro = page.locator('[data-testid="cursor-readout"]')
    ro.wait_for()
    for col in ("mass_est_kg", "mass_est_std_kg", "grade_sin_est", "grade_sin_est_std"):
        cell = ro.locator(f'tr[data-signal="{col}"] td[data-run="{a}"]')
        assert cell.inner_text() == "not yet known", col
    assert "NaN" not in ro.inner_text()
    # the true values read as numbers at the same time
    assert float(ro.locator(f'tr[data-signal="mass_kg"] td[data-run="{a}"]').inner_text()) == pytest.approx(22000.0)
    shot(page, artifacts, "estimate-band-cursor-unknown")
    # a known time: the estimate and its ±2σ as numbers
    i = int(np.argmin(np.abs(t - 30.0)))
    page.evaluate(f"window.__shiftcal.cursors.set(0, {float(t[i])})")
    m = float(ro.locator(f'tr[data-signal="mass_est_kg"] td[data-run="{a}"]').inner_text())
    band = float(ro.locator(f'tr[data-signal="mass_est_std_kg"] td[data-run="{a}"]').inner_text())
    assert m == pytest.approx(tr["mass_est_kg"][i], rel=1e-4)
    assert band == pytest.approx(2 * tr["mass_est_std_kg"][i], rel=1e-3)
    # two cursors, one of them where the mass is not known: no difference is made up
    page.evaluate(f"window.__shiftcal.cursors.set(1, {t_unknown})")
    row = ro.locator('tr[data-signal="mass_est_kg"] td')
    assert "not yet known" in row.all_inner_texts()
    assert row.all_inner_texts()[3] == "–"  # Δ of run a


def test_estimation_metrics_name_their_window(page, runs, artifacts):
    ids, _, info = runs
    open_compare(page, ids)
    table = page.locator('[data-testid="metrics-table"]')
    for rid in ids:
        summary = info[rid]["summary"]
        assert "grade_error_model_max_sin" in summary["metric_windows"]
        cell = table.locator(f'tr[data-metric="grade_error_model_max_sin"] td[data-run="{rid}"]')
        conv = summary["metrics"]["mass_convergence_time_s"]
        title = cell.get_attribute("title")
        assert summary["metric_windows"]["grade_error_model_max_sin"] in title
        if conv is None:
            assert "never" in cell.inner_text()
        else:
            assert f"from {float(f'{conv:.4g}'):g} s" in cell.inner_text()
            assert float(cell.get_attribute("data-window-from")) == pytest.approx(conv)
        pub = table.locator(f'tr[data-metric="mass_error_published_max_pct"] td[data-run="{rid}"]')
        if pub.count():
            assert float(pub.get_attribute("data-window-from")) == pytest.approx(
                summary["metrics"]["mass_valid_from_s"]
            )
    label = table.locator('tr[data-metric="grade_error_model_max_sin"] td').first
    assert "after mass convergence" in label.inner_text()
    table.scroll_into_view_if_needed()
    shot(page, artifacts, "estimate-band-metrics")
