"""A run's summary says when its scenario's gradient over time changes under a truck that barely
moves (``summary.warnings``), through the API as from Python; a road over distance and the built-ins
carry none."""

from __future__ import annotations

from tests.api.conftest import post_run

PEDAL = {"t_s": [0, 1, 6, 15], "pedal_pct": [0, 0, 30, 80]}


def _custom(**grade):
    return {"title": "pedal launch, gradient rising", "duration_s": 30.0, "mass_kg": 15000.0, "pedal": PEDAL} | grade


def test_a_gradient_over_time_under_a_standing_truck_is_warned_about(client):
    run = post_run(client, scenario=_custom(grade={"t_s": [0, 0.01, 10.01], "grade_sin": [0, 0, 0.1]}))
    (w,) = run["summary"]["warnings"]
    assert w["code"] == "grade_over_time_under_a_standing_truck"
    assert w["grade_change_sin"] > 0.03
    assert "over distance" in w["message"]
    assert run["summary"]["metrics"]["grade_change_per_m_max_sin"] == w["grade_change_sin"]
    # stored with the run: the listing and the detail say the same
    detail = client.get(f"/api/simulations/{run['id']}").json()
    assert detail["summary"]["warnings"] == run["summary"]["warnings"]


def test_a_road_over_distance_and_a_built_in_are_not(client):
    road = post_run(client, scenario=_custom(grade_over_distance={"x_m": [0, 5, 25], "grade_sin": [0, 0, 0.1]}))
    assert road["summary"]["warnings"] == []
    assert post_run(client, scenario="hill-10deg")["summary"]["warnings"] == []
