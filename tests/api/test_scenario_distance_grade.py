"""A road over distance through the API: the built-in ``depot-ramp`` listed and detailed, inline custom
scenarios with ``grade_over_distance`` run, stored, listed and re-run to the same trace, and bad roads
answered 422 naming the field and the point, with nothing stored."""

from __future__ import annotations

import csv
import io
import time

import numpy as np
import pytest

from backend.sim import Scenario, simulate
from tests.api.conftest import detail_message, post_run

ROAD = {"x_m": [0, 15, 25], "grade_sin": [0, 0, 0.06]}
CUSTOM = {
    "title": "depot ramp at 20 km/h",
    "duration_s": 40.0,
    "dt_s": 0.01,
    "mass_kg": 18000.0,
    "grade_over_distance": ROAD,
    "target_speed": {"t_s": [0, 2, 14], "speed_kmh": [0, 0, 20]},
}


def _trace(client, run_id, columns="t_s,distance_m,grade_sin,speed_kmh"):
    r = client.get(f"/api/simulations/{run_id}/trace", params={"columns": columns})
    assert r.status_code == 200, r.text
    return {k: np.asarray(v, dtype=float) for k, v in r.json()["data"].items()}


def _count_runs(client) -> int:
    r = client.get("/api/simulations", params={"limit": 1000})
    assert r.status_code == 200
    return len(r.json())


def test_the_depot_ramp_is_listed_and_detailed_with_its_road_over_distance(client):
    listed = {s["id"]: s for s in client.get("/api/scenarios").json()}
    assert "depot-ramp" in listed and "over distance" in listed["depot-ramp"]["title"]
    d = client.get("/api/scenarios/depot-ramp")
    assert d.status_code == 200
    body = d.json()
    assert body["grade"] is None
    assert body["grade_over_distance"] == {"x_m": [0.0, 15.0, 25.0], "grade_sin": [0.0, 0.0, 0.0599]}
    assert body["target_speed"]["speed_kmh"][-1] == 20.0
    # a scenario over time says so the other way round
    hill = client.get("/api/scenarios/hill-10deg").json()
    assert hill["grade_over_distance"] is None and max(hill["grade"]["grade_sin"]) == 0.1744


def test_a_built_in_road_run_matches_the_simulator(client):
    run = post_run(client, scenario="depot-ramp", seed=1)
    direct = simulate("depot-ramp", seed=1)
    assert run["summary"]["shifts"] == direct.summary["shifts"]
    assert run["summary"]["grade_over_distance"] == {"x_m": [0.0, 15.0, 25.0], "grade_sin": [0.0, 0.0, 0.0599]}
    tr = _trace(client, run["id"])  # stored as float32
    for k in ("grade_sin", "distance_m", "speed_kmh"):
        np.testing.assert_array_equal(tr[k].astype(np.float32), direct.trace[k].astype(np.float32), err_msg=k)


def test_a_custom_road_is_run_stored_listed_and_rerun_to_the_same_trace(client):
    before = _count_runs(client)
    run = post_run(client, scenario=CUSTOM, strategy="adaptive", seed=4)
    assert run["scenario"]["grade_over_distance"] == ROAD
    assert run["scenario"].get("grade") is None
    # the gradient the truck saw is the road at its position (not at a time)
    tr = _trace(client, run["id"])
    road_at_x = np.interp(tr["distance_m"], ROAD["x_m"], ROAD["grade_sin"])
    np.testing.assert_allclose(tr["grade_sin"], road_at_x, atol=1e-5)  # float32 of distance and gradient
    first = int(np.argmax(tr["grade_sin"] > 0))
    assert tr["distance_m"][first - 1] <= 15.0 < tr["distance_m"][first]
    # the simulator called directly, from the same breakpoints, gives the same run
    direct = simulate(
        Scenario.custom(
            duration_s=40.0,
            mass_kg=18000.0,
            grade_x_m=ROAD["x_m"],
            grade_sin=ROAD["grade_sin"],
            target_t_s=[0, 2, 14],
            target_speed_kmh=[0, 0, 20],
        ),
        strategy="adaptive",
        seed=4,
    )
    np.testing.assert_array_equal(tr["speed_kmh"].astype(np.float32), direct.trace["speed_kmh"].astype(np.float32))
    # stored and listed with its road
    assert _count_runs(client) == before + 1
    listed = {r["id"]: r for r in client.get("/api/simulations", params={"limit": 1000}).json()}
    assert listed[run["id"]]["scenario"]["grade_over_distance"] == ROAD
    got = client.get(f"/api/simulations/{run['id']}").json()
    # re-run: the stored scenario posted again gives the identical trace
    again = post_run(client, scenario=got["scenario"], strategy="adaptive", seed=4)
    assert again["id"] != run["id"] and again["scenario"] == got["scenario"]
    tr2 = _trace(client, again["id"])
    for k in tr:
        np.testing.assert_array_equal(tr[k], tr2[k], err_msg=k)
    # the CSV export carries the same gradient column (read back with the csv module)
    r = client.get(f"/api/simulations/{again['id']}/trace", params={"format": "csv"})
    assert r.status_code == 200, r.text
    rows = list(csv.DictReader(io.StringIO(r.text)))
    np.testing.assert_allclose([float(row["grade_sin"]) for row in rows], tr["grade_sin"], atol=1e-9)


def test_a_flat_time_grade_beside_a_road_is_accepted_and_the_road_is_in_effect(client):
    body = CUSTOM | {"grade": {"t_s": [0], "grade_sin": [0]}}
    run = post_run(client, scenario=body, seed=0, noise=False)
    assert _trace(client, run["id"])["grade_sin"].max() == pytest.approx(0.06)


BAD_ROADS = [
    ({"x_m": [0, 15, 15], "grade_sin": [0, 0, 0.06]}, "scenario.grade_over_distance.x_m", "x_m[2]"),
    ({"x_m": [0, 25, 15], "grade_sin": [0, 0, 0.06]}, "scenario.grade_over_distance.x_m", "x_m[2]"),
    ({"x_m": [0, 15, 25], "grade_sin": [0, 0, 0.5]}, "scenario.grade_over_distance.grade_sin.2", "0.35"),
    ({"x_m": [0, 15, 25], "grade_sin": [0, -0.4, 0]}, "scenario.grade_over_distance.grade_sin.1", "-0.35"),
    ({"x_m": [0, 15], "grade_sin": [0, 0, 0.06]}, "scenario.grade_over_distance", "2 breakpoints"),
    ({"x_m": [], "grade_sin": []}, "scenario.grade_over_distance.x_m", ""),
    ({"x_m": [0, 1e6], "grade_sin": [0, 0.01]}, "scenario.grade_over_distance.x_m.1", ""),
    ({"x_m": [0, 10], "grade_sin": [0, 0.01], "z": 1}, "scenario.grade_over_distance.z", ""),
    ({"x_m": [0, "far"], "grade_sin": [0, 0.01]}, "scenario.grade_over_distance.x_m.1", ""),
]


@pytest.mark.parametrize(("road", "field", "words"), BAD_ROADS)
def test_a_bad_road_is_422_naming_the_field_and_the_point_and_nothing_is_stored(client, road, field, words):
    before = _count_runs(client)
    r = client.post("/api/simulations", json={"scenario": CUSTOM | {"grade_over_distance": road}})
    assert r.status_code == 422, r.text
    problems = r.json()["detail"]["problems"]
    assert field in [p["field"] for p in problems], problems
    assert words in " ".join(p["message"] for p in problems)
    assert detail_message(r).startswith("scenario.grade_over_distance")
    assert _count_runs(client) == before


@pytest.mark.parametrize("bad", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_breakpoints_are_422(client, bad):
    # JSON has no NaN; Python's json module writes it, as careless clients do
    text = (
        '{"scenario": {"duration_s": 20, "mass_kg": 10000, "pedal": {"t_s": [0], "pedal_pct": [50]}, '
        f'"grade_over_distance": {{"x_m": [0, {bad}], "grade_sin": [0, 0.01]}}}}}}'
    )
    before = _count_runs(client)
    r = client.post("/api/simulations", content=text, headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    assert any(p["field"].startswith("scenario.grade_over_distance") for p in r.json()["detail"]["problems"])
    assert _count_runs(client) == before


def test_both_a_time_grade_and_a_road_or_neither_is_422(client):
    before = _count_runs(client)
    both = CUSTOM | {"grade": {"t_s": [0, 10], "grade_sin": [0, 0.05]}}
    r = client.post("/api/simulations", json={"scenario": both})
    assert r.status_code == 422
    msg = detail_message(r)
    assert "grade_over_distance" in msg and "over time" in msg and "over distance" in msg
    neither = {k: v for k, v in CUSTOM.items() if k != "grade_over_distance"}
    r = client.post("/api/simulations", json={"scenario": neither})
    assert r.status_code == 422
    assert "grade: required unless grade_over_distance is given" in detail_message(r)
    assert _count_runs(client) == before


def test_a_sweep_scales_the_depot_ramp_road(client):
    r = client.post(
        "/api/sweeps",
        json={
            "scenario": "depot-ramp",
            "calibration": "paper-default",
            "masses_kg": [14400],
            "peak_grades_deg": [2, 5],
            "strategies": ["baseline"],
            "noise": False,
        },
    )
    assert r.status_code == 202, r.text
    sweep_id = r.json()["id"]
    deadline = time.monotonic() + 120
    while True:
        s = client.get(f"/api/sweeps/{sweep_id}").json()
        if s["status"] in ("done", "failed") or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert s["status"] == "done", s
    climbs = {c["peak_grade_deg"]: c["metrics"] for c in s["cells"]}
    assert set(climbs) == {2.0, 5.0}
    # the steeper road costs more battery energy over the same drive
    assert climbs[5.0]["battery_energy_kwh"] > climbs[2.0]["battery_energy_kwh"]
