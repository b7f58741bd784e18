"""The compare view shows what the simulator says about a run (``summary.warnings``): a gradient over
time that changes under a truck that barely moves, and each refutation of the published mass, are named
above the metrics, for that run only."""

from __future__ import annotations

import pytest

from .conftest import shot, wait_ready

CAL = "paper-default"


@pytest.fixture(scope="module")
def runs(api):
    rising = {
        "title": "pedal launch, gradient rising over time",
        "duration_s": 30.0,
        "mass_kg": 15000.0,
        "pedal": {"t_s": [0, 1, 6, 15], "pedal_pct": [0, 0, 30, 80]},
        "grade": {"t_s": [0, 0.01, 10.01], "grade_sin": [0, 0, 0.1]},
    }
    ids = []
    for scenario in (rising, "hill-10deg"):
        r = api.post("/api/simulations", json={"scenario": scenario, "calibration": CAL, "seed": 0})
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    return ids


def test_the_warned_run_is_named_above_the_metrics(page, runs, artifacts):
    warned, plain = runs
    page.goto(f"/#/compare?runs={warned},{plain}")
    wait_ready(page, "compare", timeout_ms=90_000)
    box = page.locator('[data-testid="run-warnings"]')
    box.wait_for(timeout=60_000)
    road = box.locator('[data-code="grade_over_time_under_a_standing_truck"]')
    assert road.count() == 1
    assert road.first.get_attribute("data-run") == str(warned)
    text = road.first.inner_text()
    assert f"#{warned}:" in text and "over distance" in text
    # the launch fit's wrong mass, refuted at the first shift, is named too (when, and what it means)
    refuted = box.locator('[data-code="mass_refuted_by_a_shift_or_launch"]')
    assert refuted.count() >= 1
    assert refuted.first.get_attribute("data-run") == str(warned)
    assert "not known until confirmed" in refuted.first.inner_text()
    # hill-10deg has nothing to say
    assert box.locator(f'[data-run="{plain}"]').count() == 0
    shot(page, artifacts, "run-warnings")


def test_the_launcher_says_so_when_a_drawn_gradient_over_time_rises_under_the_standing_truck(page, api, artifacts):
    page.goto("/#/run")
    wait_ready(page, "run")
    page.locator('[data-testid="scenario-__custom"]').check(force=True)
    pad = page.locator('[data-testid="drawpad"]')
    pad.wait_for(state="visible")
    assert page.locator('[data-testid="drawpad-axis"]').input_value() == "time"
    page.locator('[data-testid="drawpad-duration"]').fill("30")
    page.locator('[data-testid="drawpad-duration"]').dispatch_event("change")
    page.locator('[data-testid="mass-input"]').fill("22000")
    page.locator('[data-testid="strategy-baseline"]').check(force=True)
    box = pad.bounding_box()

    def at(t_s, deg):  # pad coordinates: 0–30 s left to right, 0–15° bottom to top
        x = box["x"] + min(max(box["width"] * t_s / 30.0, 1.0), box["width"] - 1.0)
        return x, box["y"] + min(max(box["height"] * (1.0 - deg / 15.0), 1.0), box["height"] - 1.0)

    # 0 → 8° within the first 3 s (the truck has not moved yet), then held
    page.mouse.move(*at(0.0, 0.0))
    page.mouse.down()
    for t_s, deg in ((3.0, 8.0), (30.0, 8.0)):
        page.mouse.move(*at(t_s, deg), steps=15)
    page.mouse.up()
    page.locator('[data-testid="launch"]').click()
    page.wait_for_selector('[data-testid="compare-new"]', timeout=120_000)
    warning = page.locator('[data-testid="launch-warning"][data-code="grade_over_time_under_a_standing_truck"]')
    warning.wait_for(timeout=10_000)
    assert "over distance" in warning.inner_text()
    shot(page, artifacts, "launch-warning")


def test_each_refutation_is_marked_on_the_mass_plot(page, api, runs, artifacts):
    """Where a test refuted the published mass, the mass panel has a marker on the last value shown before
    it (what was wrong), at the warning's time, and nothing for the run without a refutation."""
    warned, plain = runs
    detail = api.get(f"/api/simulations/{warned}").json()
    times = [w["t_s"] for w in detail["summary"]["warnings"] if w["code"].startswith("mass_refuted_by")]
    assert times
    page.goto(f"/#/compare?runs={warned},{plain}")
    wait_ready(page, "compare", timeout_ms=90_000)
    page.wait_for_selector('[data-testid="compare-plot"][data-rendered="1"]', timeout=90_000)
    marks = page.evaluate("""() => document.querySelector('[data-testid="compare-plot"]').data
        .filter((t) => t.meta && t.meta.panel === 'mass' && t.meta.column === 'refutations')
        .map((t) => ({run: t.meta.run, x: t.x, y: t.y, text: t.text}))""")
    assert [m["run"] for m in marks] == [str(warned)]
    assert marks[0]["x"] == times
    assert all(isinstance(y, (int, float)) and y > 1000.0 for y in marks[0]["y"]), marks
    assert marks[0]["text"][0] == "a shift or launch test"
    lines = page.evaluate("""() => (document.querySelector('[data-testid="compare-plot"]').layout.shapes || [])
        .filter((s) => (s.name || '').startsWith('refuted:')).map((s) => s.x0)""")
    assert lines == times
    shot(page, artifacts, "refutation-marks", full_page=True)
