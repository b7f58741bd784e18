"""The energy section of the compare view: the breakdown per run and the efficiency map with a run's
operating points, as a browser shows them."""

from __future__ import annotations

import pytest

from tests.browser.conftest import shot, wait_ready

pytestmark = pytest.mark.browser


def test_compare_shows_energy_breakdown_and_efficiency_map(page, api, artifacts):
    ids = []
    for strategy in ("baseline", "adaptive"):
        r = api.post("/api/simulations", json={"scenario": "stop-and-go", "strategy": strategy, "seed": 0})
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    runs = {i: api.get(f"/api/simulations/{i}").json() for i in ids}
    page.goto(f"/#/compare?runs={','.join(map(str, ids))}")
    wait_ready(page, "compare", timeout_ms=90_000)
    page.wait_for_selector('[data-testid="energy-breakdown"][data-rendered="1"]', timeout=60_000)
    page.wait_for_selector('[data-testid="efficiency-map"][data-rendered="1"]', timeout=60_000)
    # one bar trace per run, with the run's losses by source
    bars = page.evaluate("""() => document.querySelector('[data-testid="energy-breakdown"]').data
        .map((t) => ({name: t.name, x: t.x, y: t.y}))""")
    assert len(bars) == 2
    for trace, i in zip(bars, ids, strict=True):
        bd = runs[i]["summary"]["metrics"]["energy_breakdown_kwh"]
        assert trace["name"].startswith(f"#{i}")
        assert trace["y"][trace["x"].index("motor")] == pytest.approx(bd["motor"])
        assert trace["y"][trace["x"].index("aero")] == pytest.approx(bd["aero"])
    kwh100 = page.locator('[data-testid="energy-table"] tbody tr', has_text="kWh/100 km").inner_text()
    assert f"{runs[ids[0]]['summary']['metrics']['kwh_per_100km']:.4g}"[:4] in kwh100.replace(",", "")
    # the map: efficiency of the calibration, and the run's time at its operating points
    heat, points = page.evaluate("""() => { const d = document.querySelector('[data-testid="efficiency-map"]').data;
        return [d.find((t) => t.type === 'heatmap'), d.find((t) => t.type === 'scatter')]; }""")
    z = [v for row in heat["z"] for v in row if v is not None]  # null: beyond the motor's envelope
    assert 94 <= max(z) <= 98 and min(z) < 80  # (within the 180 kW envelope: up to 96.0 %; 97.4 % beyond it)
    assert min(heat["y"]) < 0 < max(heat["y"])  # generating and motoring
    seconds = sum(float(s.split()[0]) for s in points["text"])
    assert 20 < seconds <= 130  # the run's time with torque on the motor, of its 130 s
    assert any(t < 0 for t in points["y"]) and any(t > 0 for t in points["y"])  # regeneration and driving
    page.locator('[data-testid="energy-section"]').scroll_into_view_if_needed()
    shot(page, artifacts, "energy-compare", full_page=True)
