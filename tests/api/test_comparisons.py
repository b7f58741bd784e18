"""GET /api/comparisons: common time base, metrics side by side, shift events."""

from __future__ import annotations

import numpy as np
import pytest

from tests.api.conftest import detail_message, post_run


@pytest.fixture(scope="module")
def runs(client):
    a = post_run(client, strategy="baseline", seed=1)
    b = post_run(client, strategy="baseline", seed=1, mass_kg=14400)
    custom = {
        "duration_s": 30,
        "dt_s": 0.02,
        "mass_kg": 22000,
        "grade": {"t_s": [0, 10], "grade_sin": [0, 0.05]},
        "pedal": {"t_s": [0, 2], "pedal_pct": [0, 80]},
    }
    c = post_run(client, scenario=custom, seed=1)
    return a, b, c


def trace(client, run_id, columns):
    return client.get(f"/api/simulations/{run_id}/trace", params={"columns": columns}).json()["data"]


def test_same_step_runs_are_compared_sample_by_sample(client, runs):
    a, b, _ = runs
    r = client.get("/api/comparisons", params={"runs": f"{a['id']},{b['id']}"})
    assert r.status_code == 200, r.text
    cmp = r.json()
    assert [x["id"] for x in cmp["runs"]] == [a["id"], b["id"]]
    t = np.asarray(cmp["t_s"])
    assert t[0] == 0.0 and t.size == 6000 and np.allclose(np.diff(t), 0.01)
    for run in (a, b):
        got = cmp["traces"][str(run["id"])]
        ref = trace(client, run["id"], "speed_kmh,gear")
        assert got["speed_kmh"] == ref["speed_kmh"]
        assert got["gear"] == ref["gear"]
    assert cmp["shifts"] == {str(a["id"]): a["summary"]["shifts"], str(b["id"]): b["summary"]["shifts"]}


def test_metrics_side_by_side_with_differences_to_the_first_run(client, runs):
    a, b, _ = runs
    cmp = client.get("/api/comparisons", params={"runs": f"{a['id']},{b['id']}"}).json()
    rows = {m["metric"]: m for m in cmp["metrics"]}
    assert set(rows) == set(a["summary"]["metrics"]) | set(b["summary"]["metrics"])
    dist = rows["distance_m"]
    va, vb = a["summary"]["metrics"]["distance_m"], b["summary"]["metrics"]["distance_m"]
    assert dist["values"] == {str(a["id"]): va, str(b["id"]): vb}
    assert dist["diff"][str(a["id"])] == 0.0
    assert dist["diff"][str(b["id"])] == pytest.approx(vb - va)
    assert vb > va  # the lighter truck gets further up the hill
    nested = rows["time_in_gear_s"]  # a dict-valued metric has no numeric difference
    assert all(v is None for v in nested["diff"].values())


def test_different_steps_and_durations_use_the_overlap_at_the_coarsest_step(client, runs):
    a, _, c = runs
    cmp = client.get("/api/comparisons", params={"runs": f"{a['id']},{c['id']}", "columns": "speed_kmh,gear"}).json()
    t = np.asarray(cmp["t_s"])
    assert np.allclose(np.diff(t), 0.02) and t[-1] <= 30.0 and t[-1] >= 29.9
    assert set(cmp["traces"][str(a["id"])]) == {"speed_kmh", "gear"}
    ref = trace(client, a["id"], "speed_kmh")
    expect = np.interp(t, ref["t_s"], ref["speed_kmh"])
    np.testing.assert_allclose(cmp["traces"][str(a["id"])]["speed_kmh"], expect, rtol=1e-6, atol=1e-5)
    gears = set(cmp["traces"][str(c["id"])]["gear"])
    assert gears <= {1.0, 2.0, 3.0}  # gears are held, never interpolated between


def test_explicit_step(client, runs):
    a, b, _ = runs
    cmp = client.get("/api/comparisons", params={"runs": f"{a['id']},{b['id']}", "dt_s": 0.5}).json()
    assert len(cmp["t_s"]) == 120 and cmp["t_s"][1] == 0.5


@pytest.mark.parametrize(
    ("runs_param", "status", "word"),
    [
        ("abc", 422, "abc"),
        ("", 422, "runs"),
        ("1,2,3,4,5,6,7,8,9", 422, "at most"),
        ("1,999999", 404, "999999"),
        ("0", 422, "0"),
    ],
)
def test_bad_run_lists(client, runs, runs_param, status, word):
    r = client.get("/api/comparisons", params={"runs": runs_param})
    assert r.status_code == status
    assert word in detail_message(r)


def test_unknown_column_is_422(client, runs):
    a, b, _ = runs
    r = client.get("/api/comparisons", params={"runs": f"{a['id']},{b['id']}", "columns": "flux_capacitor"})
    assert r.status_code == 422 and "flux_capacitor" in detail_message(r)
    assert client.get("/api/comparisons").status_code == 422  # runs is required
