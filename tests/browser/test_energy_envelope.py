"""Energy in the dashboard, issue 11: the compare view's efficiency map is drawn only where the motor can run
(within the run's torque/power envelope), and the sweeps view lists kWh/100 km per cell."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.browser.conftest import shot, wait_ready

pytestmark = pytest.mark.browser


def test_efficiency_map_is_masked_to_the_motor_envelope(page, api, artifacts):
    r = api.post("/api/simulations", json={"scenario": "hill-10deg", "strategy": "adaptive", "seed": 0})
    assert r.status_code == 201, r.text
    run = r.json()
    env = run["summary"]["motor_envelope"]
    page.goto(f"/#/compare?runs={run['id']}")
    wait_ready(page, "compare", timeout_ms=90_000)
    page.wait_for_selector('[data-testid="efficiency-map"][data-rendered="1"]', timeout=60_000)
    data = page.evaluate("""() => document.querySelector('[data-testid="efficiency-map"]').data
        .map((t) => ({type: t.type, name: t.name || '', x: t.x, y: t.y, z: t.z || null}))""")
    heat = next(t for t in data if t["type"] == "heatmap")
    contour = next(t for t in data if t["type"] == "contour")
    limit = np.interp(np.abs(heat["x"]), env["speed_rpm"], env["torque_nm"])
    drawn = inside = 0
    for i, torque in enumerate(heat["y"]):
        for j, _speed in enumerate(heat["x"]):
            reachable = abs(torque) <= limit[j] + 1e-6
            value = heat["z"][i][j]
            # a cell is drawn exactly when the motor can reach it, and then with the calibration's efficiency
            assert (value is not None) == reachable, (heat["x"][j], torque, value)
            assert (contour["z"][i][j] is not None) == reachable
            drawn += value is not None
            inside += reachable
    assert 0 < drawn == inside < len(heat["x"]) * len(heat["y"])
    # 580 Nm is out of reach above the base speed, and nothing at all at the maximum speed
    col_12k = heat["x"].index(12000)
    assert all(row[col_12k] is None for row in heat["z"])
    row_580 = heat["y"].index(580)
    assert heat["z"][row_580][heat["x"].index(2000)] is not None
    assert heat["z"][row_580][heat["x"].index(6000)] is None
    # the envelope is drawn for motoring and generating, from the run's own summary
    lines = {t["name"]: t for t in data if t["type"] == "scatter" and t["name"].startswith("envelope")}
    assert set(lines) == {"envelope (motoring)", "envelope (generating)"}
    assert lines["envelope (motoring)"]["y"] == pytest.approx(env["torque_nm"])
    assert lines["envelope (generating)"]["y"] == pytest.approx([-t for t in env["torque_nm"]])
    # the run's operating points lie within it (points at bin centres: 500 rpm, 25 Nm bins)
    points = next(t for t in data if t["type"] == "scatter" and t["name"].startswith("run #"))
    for speed, torque in zip(points["x"], points["y"], strict=True):
        reach = max(np.interp(abs(speed) + d, env["speed_rpm"], env["torque_nm"]) for d in (-250, 0, 250))
        assert abs(torque) <= reach + 12.5 + 1e-6
    assert "envelope" in page.locator('[data-testid="efficiency-note"]').inner_text()
    page.locator('[data-testid="efficiency-map"]').scroll_into_view_if_needed()
    shot(page, artifacts, "efficiency-map-envelope")


def _wait_sweep(api, sid, timeout_s=300):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = api.get(f"/api/sweeps/{sid}").json()
        if st["status"] in ("done", "failed"):
            assert st["status"] == "done", st
            return st
        time.sleep(0.3)
    raise AssertionError(f"sweep {sid} did not finish")


def test_sweeps_view_lists_kwh_per_100km_per_cell(page, api, artifacts):
    grid = {
        "scenario": "hill-10deg",
        "calibration": "paper-default",
        "masses_kg": [6800, 22000],
        "peak_grades_deg": [0, 6],
        "strategies": ["baseline", "adaptive"],
        "seed": 0,
        "noise": False,
    }
    r = api.post("/api/sweeps", json=grid)
    assert r.status_code in (201, 202), r.text
    sweep = _wait_sweep(api, r.json()["id"])
    page.goto(f"/#/sweeps?id={sweep['id']}")
    wait_ready(page, "sweeps")
    table = page.locator('[data-testid="sweep-cells"]')
    table.wait_for(timeout=60_000)
    head = table.locator('th[data-col="kwh_per_100km"]').inner_text()
    assert "100 km" in head and "kWh" in head
    rows = table.locator("tbody tr")
    assert rows.count() == len(sweep["cells"]) == 8
    shown = {}
    for k in range(rows.count()):
        row = rows.nth(k)
        cell = (
            row.get_attribute("data-strategy"),
            float(row.get_attribute("data-mass")),
            float(row.get_attribute("data-grade")),
        )
        shown[cell] = float(row.locator('td[data-col="kwh_per_100km"]').inner_text())
    for c in sweep["cells"]:
        want = c["metrics"]["kwh_per_100km"]
        assert shown[(c["strategy"], float(c["mass_kg"]), float(c["peak_grade_deg"]))] == pytest.approx(want, rel=1e-3)
    # physics, as the column shows it: a heavier truck and a steeper hill cost more energy per 100 km
    for strategy in ("baseline", "adaptive"):
        assert shown[(strategy, 22000.0, 0.0)] > shown[(strategy, 6800.0, 0.0)]
        assert shown[(strategy, 22000.0, 6.0)] > shown[(strategy, 22000.0, 0.0)]
    # the metric picked for the maps joins the table as a column
    page.select_option('[data-testid="sweep-metric"]', "regen_share")
    assert table.locator('th[data-col="regen_share"]').count() == 1
    table.scroll_into_view_if_needed()
    shot(page, artifacts, "sweep-cells-kwh", full_page=True)
