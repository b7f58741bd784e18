"""The launcher's gradient over time or over distance: the drawing pad's choice changes its axis (label, unit,
resolution), a road drawn over distance is launched as ``grade_over_distance`` and met at its distance in the
trace; the built-in ``depot-ramp`` previews its road against a distance axis."""

from __future__ import annotations

import re

import numpy as np
import pytest

from .conftest import shot, wait_ready


def _run_id(page) -> int:
    page.wait_for_selector('[data-testid="compare-new"]', timeout=120_000)
    return int(re.findall(r"#(\d+)", page.locator('[data-testid="launch-status"]').inner_text())[0])


def test_a_road_drawn_over_distance_is_launched_and_met_at_its_distance(page, api, artifacts):
    page.goto("/#/run")
    wait_ready(page, "run")
    page.locator('[data-testid="scenario-__custom"]').check(force=True)
    pad = page.locator('[data-testid="drawpad"]')
    pad.wait_for(state="visible")
    hint = page.locator('[data-testid="drawpad-hint"]')
    # over time by default: seconds on the axis, no road length
    assert page.locator('[data-testid="drawpad-axis"]').input_value() == "time"
    assert "time runs left to right" in hint.inner_text() and " s, 1 s resolution" in hint.inner_text()
    assert not page.locator('[data-testid="drawpad-length"]').is_visible()
    assert "over time (s)" in pad.get_attribute("aria-label")
    # over distance: the road length appears, the axis and its unit change
    page.select_option('[data-testid="drawpad-axis"]', "distance")
    assert page.locator('[data-testid="drawpad-length"]').is_visible()
    page.locator('[data-testid="drawpad-length"]').fill("200")
    page.locator('[data-testid="drawpad-length"]').dispatch_event("change")
    assert "distance from the start runs left to right (0–200 m, 5 m resolution)" in hint.inner_text()
    assert "over distance (m)" in pad.get_attribute("aria-label") and pad.get_attribute("data-axis") == "distance"
    page.locator('[data-testid="drawpad-duration"]').fill("45")
    page.locator('[data-testid="drawpad-duration"]').dispatch_event("change")
    page.select_option('[data-testid="drawpad-driver"]', "speed")
    page.locator('[data-testid="drawpad-speed"]').fill("20")
    page.locator('[data-testid="mass-input"]').fill("14400")
    page.locator('[data-testid="strategy-baseline"]').check(force=True)
    box = pad.bounding_box()

    def at(x_m, deg):  # pad coordinates: 0–200 m left to right, 0–15° bottom to top
        x = box["x"] + min(max(box["width"] * x_m / 200.0, 1.0), box["width"] - 1.0)
        return x, box["y"] + min(max(box["height"] * (1.0 - deg / 15.0), 1.0), box["height"] - 1.0)

    # flat to 60 m, up to 4° at 90 m, held to the end
    page.mouse.move(*at(0.0, 0.0))
    page.mouse.down()
    for x_m, deg in ((60.0, 0.0), (90.0, 4.0), (200.0, 4.0)):
        page.mouse.move(*at(x_m, deg), steps=15)
    page.mouse.up()
    shot(page, artifacts, "launcher-road-over-distance")
    page.locator('[data-testid="launch"]').click()
    run_id = _run_id(page)
    run = api.get(f"/api/simulations/{run_id}").json()
    scn = run["scenario"]
    assert scn.get("grade") is None and scn["duration_s"] == 45
    road = scn["grade_over_distance"]
    x_pts, deg = np.asarray(road["x_m"]), np.degrees(np.arcsin(road["grade_sin"]))
    assert x_pts[0] == 0 and x_pts[-1] == 200 and np.allclose(np.diff(x_pts), 5.0)
    assert np.all(np.abs(deg[x_pts <= 55]) < 0.4) and np.all(np.abs(deg[x_pts >= 95] - 4.0) < 0.4)
    tr = api.get(f"/api/simulations/{run_id}/trace", params={"columns": "t_s,distance_m,grade_sin"}).json()["data"]
    x, g = np.asarray(tr["distance_m"]), np.asarray(tr["grade_sin"])
    np.testing.assert_allclose(g, np.interp(x, x_pts, road["grade_sin"]), atol=1e-5)
    assert x.max() > 120.0, "the truck gets onto the drawn climb"
    # the gradient the truck saw rose where the road does, whatever time it got there
    first = int(np.argmax(g > 0.005))
    assert 55.0 <= x[first] <= 70.0


def test_switching_back_to_time_launches_a_profile_over_time(page, api):
    page.goto("/#/run")
    wait_ready(page, "run")
    page.locator('[data-testid="scenario-__custom"]').check(force=True)
    page.select_option('[data-testid="drawpad-axis"]', "distance")
    page.get_by_role("button", name="10° hill").click()
    page.select_option('[data-testid="drawpad-axis"]', "time")
    assert not page.locator('[data-testid="drawpad-length"]').is_visible()
    page.locator('[data-testid="strategy-baseline"]').check(force=True)
    page.locator('[data-testid="launch"]').click()
    scn = api.get(f"/api/simulations/{_run_id(page)}").json()["scenario"]
    assert scn.get("grade_over_distance") is None
    assert scn["grade"]["t_s"] == list(range(61)) and max(scn["grade"]["grade_sin"]) == pytest.approx(0.17365, abs=1e-4)


def test_the_depot_ramp_previews_its_road_over_distance(page, artifacts):
    page.goto("/#/run")
    wait_ready(page, "run")
    radio = page.locator('[data-testid="scenario-depot-ramp"]')
    assert "over distance" in page.locator("label", has=radio).inner_text()
    radio.check(force=True)
    page.wait_for_function("""() => { const d = document.querySelector('[data-testid="scenario-preview"]');
        return !!d && d.dataset.gradeOver === 'distance' && !!d.data && !!d.layout && !!d.layout.xaxis2; }""")
    preview = page.evaluate("""() => { const d = document.querySelector('[data-testid="scenario-preview"]');
        return { traces: d.data.map((t) => ({ name: t.name, x: t.x, y: t.y, xaxis: t.xaxis || 'x' })),
                 x2: d.layout.xaxis2.title.text, x1: d.layout.xaxis.title.text }; }""")
    road = next(t for t in preview["traces"] if "gradient" in t["name"])
    assert road["xaxis"] == "x2" and "over distance" in road["name"]
    assert road["x"][:3] == [0, 15, 25] and road["y"][2] == pytest.approx(np.degrees(np.arcsin(0.0599)), abs=1e-6)
    assert preview["x2"].startswith("x [m]") and preview["x1"] == "t [s]"
    speed = next(t for t in preview["traces"] if t["name"].startswith("target speed"))
    assert speed["xaxis"] == "x" and max(speed["y"]) == 20
    shot(page, artifacts, "launcher-depot-ramp-preview")
