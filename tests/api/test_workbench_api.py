"""Read-only API additions of the dashboard workbench (issue 16) and the one sweep runner (issue 13):
GET /api/sweeps, sweep cells with the hill metrics, one peak-gradient bound, a parameter's values across
versions, and who released a version."""

from __future__ import annotations

import time

import pytest

from backend.sim.hill_scaling import MAX_PEAK_GRADE_DEG, scaled_scenario
from backend.sim.scenarios import get_scenario
from backend.sim.sweep import sweep
from tests.api.conftest import detail_message

GRID = {
    "scenario": "hill-10deg",
    "masses_kg": [14400, 22000],
    "peak_grades_deg": [6, 10],
    "strategies": ["baseline", "adaptive"],
    "seed": 2,
    "noise": True,
}


def wait_done(client, sweep_id, timeout_s=180.0):
    deadline = time.monotonic() + timeout_s
    st = None
    while time.monotonic() < deadline:
        st = client.get(f"/api/sweeps/{sweep_id}").json()
        if st["status"] in ("done", "failed"):
            return st
        time.sleep(0.1)
    raise AssertionError(f"sweep {sweep_id} did not finish: {st}")


def test_api_and_cli_sweeps_are_one_runner(client):
    """The API's cells carry the same hill metrics as the CLI's sweep of the same grid, to the digit."""
    r = client.post("/api/sweeps", json=GRID)
    assert r.status_code == 202, r.text
    st = wait_done(client, r.json()["id"])
    assert st["status"] == "done", st
    api_cells = {(c["strategy"], c["mass_kg"], c["peak_grade_deg"]): c["metrics"] for c in st["cells"]}
    cli = sweep(
        GRID["masses_kg"],
        GRID["peak_grades_deg"],
        strategies=tuple(GRID["strategies"]),
        scenario=GRID["scenario"],
        seed=GRID["seed"],
        noise=GRID["noise"],
        workers=0,
    )
    assert len(cli.cells) == len(api_cells) == 8
    for c in cli.cells:
        got = api_cells[(c.strategy, c.mass_kg, c.peak_grade_deg)]
        for key in (
            "min_hill_speed_kmh",
            "time_to_climb_s",
            "hill_distance_m",
            "shift_count",
            "hunting_count",
            "energy_kwh",
        ):
            assert got[key] == c.metrics[key], (key, c.strategy, c.mass_kg, c.peak_grade_deg)
        assert got["time_to_climb_s"] is not None and got["min_hill_speed_kmh"] > 0
    # time to climb: both strategies of a cell climb the same stretch, so at most one of them is slower
    # than the hill's hold, and a heavier truck takes at least as long on the steeper hill
    assert (
        api_cells[("baseline", 22000.0, 10.0)]["min_hill_speed_kmh"]
        < api_cells[("baseline", 22000.0, 6.0)]["min_hill_speed_kmh"]
    )


def test_past_sweeps_list_names_calibration_version_scenario_status(client):
    ids = [
        client.post(
            "/api/sweeps", json=GRID | {"masses_kg": [m], "peak_grades_deg": [5], "strategies": ["baseline"]}
        ).json()["id"]
        for m in (9000, 12000)
    ]
    for i in ids:
        wait_done(client, i)
    r = client.get("/api/sweeps")
    assert r.status_code == 200, r.text
    rows = r.json()
    listed = [row["id"] for row in rows]
    assert listed == sorted(listed, reverse=True), "newest first"
    assert set(ids) <= set(listed)
    row = next(x for x in rows if x["id"] == ids[1])
    assert row["calibration"] == "paper-default" and row["version"] >= 1
    assert row["scenario"] == "hill-10deg" and row["status"] == "done" and row["masses_kg"] == [12000.0]
    assert row["created_at"] and "cells" not in row
    page = client.get("/api/sweeps", params={"limit": 1}).json()
    assert len(page) == 1 and page[0]["id"] == listed[0]
    assert client.get("/api/sweeps", params={"limit": 0}).status_code == 422


def test_one_peak_gradient_bound_for_cli_and_api(client):
    hill = get_scenario("hill-10deg")
    steepest = scaled_scenario(hill, MAX_PEAK_GRADE_DEG)
    assert max(steepest.grade.values) == pytest.approx(0.3420201, rel=1e-6)
    with pytest.raises(ValueError, match="outside"):
        scaled_scenario(hill, MAX_PEAK_GRADE_DEG + 0.5)
    # 20° was accepted by the API and refused by the CLI before: now both take it, and both refuse 20.5°
    steep = sweep([6800.0], [20.0], strategies=("baseline",), workers=0).cells[0].metrics
    assert steep["min_hill_speed_kmh"] is not None and steep["hill_distance_m"] is not None
    with pytest.raises(ValueError, match="peak_grades_deg"):
        sweep([22000.0], [20.5], strategies=("baseline",), workers=0)
    ok = client.post(
        "/api/sweeps", json=GRID | {"masses_kg": [6800], "peak_grades_deg": [20], "strategies": ["baseline"]}
    )
    assert ok.status_code == 202, ok.text
    assert wait_done(client, ok.json()["id"])["status"] == "done"
    bad = client.post("/api/sweeps", json=GRID | {"peak_grades_deg": [20.5]})
    assert bad.status_code == 422
    assert any(p["field"] == "peak_grades_deg.0" for p in bad.json()["detail"]["problems"])


def test_flat_scenario_sweeps_at_zero_and_refuses_a_hill(client):
    r = client.post(
        "/api/sweeps",
        json=GRID
        | {"scenario": "estimator-flat", "peak_grades_deg": [0], "masses_kg": [10000], "strategies": ["baseline"]},
    )
    assert r.status_code == 202, r.text
    st = wait_done(client, r.json()["id"])
    assert st["status"] == "done" and st["cells"][0]["metrics"]["min_hill_speed_kmh"] is None
    r = client.post("/api/sweeps", json=GRID | {"scenario": "estimator-flat", "peak_grades_deg": [4]})
    assert r.status_code == 422 and "flat" in detail_message(r)


def _new_version(client, name, base, changes, message):
    r = client.post(
        f"/api/calibrations/{name}/versions",
        json={"base_version": base, "author": "pytest", "message": message, "changes": changes},
    )
    assert r.status_code == 201, r.text
    return r.json()["number"]


def test_parameter_values_across_versions(client):
    name = "values-history"
    r = client.post(
        "/api/calibrations",
        json={"name": name, "from_calibration": "paper-default", "author": "pytest", "message": "copy"},
    )
    assert r.status_code == 201, r.text
    v1 = r.json()["head_version"]
    v2 = _new_version(client, name, v1, {"SHFT_MinTimeInGear_s": {"values": 2.5}}, "hold gears longer")
    v3 = _new_version(client, name, v2, {"SHFT_Up12_kmh": {"values": [14, 15, 16, 17, 18, 19]}}, "other")
    v4 = _new_version(client, name, v3, {"SHFT_MinTimeInGear_s": {"values": 3.0}}, "even longer")
    r = client.get(f"/api/calibrations/{name}/parameters/SHFT_MinTimeInGear_s/values")
    assert r.status_code == 200, r.text
    rows = r.json()
    assert [x["version"] for x in rows] == [v1, v2, v4]  # v3 did not touch it
    assert [x["parameter"]["values"] for x in rows[1:]] == [2.5, 3.0]
    assert rows[2]["message"] == "even longer" and rows[2]["author"] == "ann" and rows[2]["change"] == "changed"
    assert rows[1]["parameter"]["unit"] == "s"
    assert client.get(f"/api/calibrations/{name}/parameters/NOPE/values").status_code == 404
    assert client.get("/api/calibrations/nobody/parameters/SHFT_Up12_kmh/values").status_code == 404


def test_release_record_names_who_and_when(client):
    name = "release-record"
    r = client.post(
        "/api/calibrations",
        json={"name": name, "from_calibration": "paper-default", "author": "pytest", "message": "copy"},
    )
    v1 = r.json()["head_version"]
    before = client.get(f"/api/calibrations/{name}/versions/{v1}/release")
    assert before.status_code == 200, before.text
    assert before.json()["released"] is False and before.json()["released_by"] is None
    rel = client.post(f"/api/calibrations/{name}/versions/{v1}/release")
    assert rel.status_code == 200, rel.text
    after = client.get(f"/api/calibrations/{name}/versions/{v1}/release").json()
    assert after["released"] is True and after["released_at"] and after["reference_version"] == v1
    listed = next(v for v in client.get(f"/api/calibrations/{name}/versions").json() if v["number"] == v1)
    assert listed["released_at"][:19] == after["released_at"][:19]
    assert client.get(f"/api/calibrations/{name}/versions/99/release").status_code == 404
