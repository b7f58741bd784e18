"""A run's summary says when its scenario's gradient over time changes under a truck that barely
moves (``summary.warnings``), through the API as from Python; a road over distance and the built-ins
carry none."""

from __future__ import annotations

from tests.api.conftest import post_run

PEDAL = {"t_s": [0, 1, 6, 15], "pedal_pct": [0, 0, 30, 80]}


def _custom(**grade):
    return {"title": "pedal launch, gradient rising", "duration_s": 30.0, "mass_kg": 15000.0, "pedal": PEDAL} | grade


ROAD_CODE = "grade_over_time_under_a_standing_truck"


def _road(run):
    return [w for w in run["summary"]["warnings"] if w["code"] == ROAD_CODE]


def test_a_gradient_over_time_under_a_standing_truck_is_warned_about(client):
    run = post_run(client, scenario=_custom(grade={"t_s": [0, 0.01, 10.01], "grade_sin": [0, 0, 0.1]}))
    (w,) = _road(run)
    assert w["code"] == "grade_over_time_under_a_standing_truck"
    assert w["grade_change_sin"] > 0.03
    assert "over distance" in w["message"]
    assert run["summary"]["metrics"]["grade_change_per_m_max_sin"] == w["grade_change_sin"]
    # stored with the run: the listing and the detail say the same
    detail = client.get(f"/api/simulations/{run['id']}").json()
    assert detail["summary"]["warnings"] == run["summary"]["warnings"]


def test_a_road_over_distance_and_a_built_in_are_not(client):
    road = post_run(client, scenario=_custom(grade_over_distance={"x_m": [0, 5, 25], "grade_sin": [0, 0, 0.1]}))
    assert _road(road) == []
    assert post_run(client, scenario="hill-10deg")["summary"]["warnings"] == []


def test_each_refutation_of_the_mass_is_a_warning_with_its_time(client):
    """The launch fit's mass on a gradient rising over time is refuted by the first shift; the foot of
    ``depot-ramp`` at 18 t (seed 3) by the road test. Each is named with its time, counted in the metrics, and the
    mass is not known right after it."""
    rising = post_run(client, scenario=_custom(grade={"t_s": [0, 0.01, 10.01], "grade_sin": [0, 0, 0.1]}))
    depot = post_run(client, scenario="depot-ramp", mass_kg=18000.0, seed=3)
    for run, code in ((rising, "mass_refuted_by_a_shift_or_launch"), (depot, "mass_refuted_by_the_road_test")):
        refuted = [w for w in run["summary"]["warnings"] if w["code"].startswith("mass_refuted_by")]
        assert refuted and refuted[0]["code"] == code
        assert run["summary"]["metrics"]["mass_refutations"] == len(refuted)
        data = client.get(f"/api/simulations/{run['id']}/trace", params={"columns": "t_s,mass_est_valid"}).json()[
            "data"
        ]
        t, valid = data["t_s"], data["mass_est_valid"]
        k = min(range(len(t)), key=lambda i: abs(t[i] - refuted[0]["t_s"]))
        assert valid[k] == 0, "not known at the refutation"
        assert valid[k - 1] == 1, "known (and wrong) just before it"
    assert 9.7 < depot["summary"]["warnings"][0]["t_s"] < 12.5  # on the ramp's foot (15–25 m: 9.8–12.2 s)
