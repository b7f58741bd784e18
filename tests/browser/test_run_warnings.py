"""The compare view shows what the simulator says about a run's scenario (``summary.warnings``): a
gradient over time that changes under a truck that barely moves is named above the metrics, for that
run only."""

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
    lines = box.locator("[data-run]")
    assert lines.count() == 1
    assert lines.first.get_attribute("data-run") == str(warned)
    assert lines.first.get_attribute("data-code") == "grade_over_time_under_a_standing_truck"
    text = lines.first.inner_text()
    assert f"#{warned}:" in text and "over distance" in text
    shot(page, artifacts, "run-warnings")
