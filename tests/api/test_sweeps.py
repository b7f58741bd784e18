"""POST /api/sweeps, GET /api/sweeps/{id}, GET /api/sweeps/{id}/events (server-sent events)."""

from __future__ import annotations

import json
import math
import time

import pytest

from backend.sim import get_scenario, simulate
from tests.api.conftest import app_client, detail_message

GRID = {
    "scenario": "hill-10deg",
    "masses_kg": [6800, 22000],
    "peak_grades_deg": [5, 10],
    "strategies": ["baseline"],
    "seed": 0,
    "noise": False,
}


def wait_done(client, sweep_id, timeout_s=120.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = client.get(f"/api/sweeps/{sweep_id}").json()
        if st["status"] in ("done", "failed"):
            return st
        time.sleep(0.1)
    raise AssertionError(f"sweep {sweep_id} did not finish: {st}")


def parse_sse(text: str) -> list[tuple[str, dict]]:
    events = []
    for block in text.strip().split("\n\n"):
        lines = [ln for ln in block.splitlines() if not ln.startswith(":")]
        if not lines:
            continue
        ev = next(ln[len("event: ") :] for ln in lines if ln.startswith("event: "))
        data = json.loads(next(ln[len("data: ") :] for ln in lines if ln.startswith("data: ")))
        events.append((ev, data))
    return events


def test_sweep_grid_matches_direct_simulations(client):
    r = client.post("/api/sweeps", json=GRID)
    assert r.status_code == 202, r.text
    created = r.json()
    assert created["total"] == 4
    st = wait_done(client, created["id"])
    assert st["status"] == "done" and st["done"] == st["total"] == 4 and st["error"] is None
    assert st["masses_kg"] == [6800, 22000] and st["peak_grades_deg"] == [5, 10]
    assert st["version"] == 1  # the exact version the sweep ran on
    cells = {(c["strategy"], c["mass_kg"], c["peak_grade_deg"]): c["metrics"] for c in st["cells"]}
    assert len(cells) == 4
    hill = get_scenario("hill-10deg")
    direct = simulate(
        hill.with_peak_grade(math.sin(math.radians(5))), strategy="baseline", mass_kg=22000, seed=0, noise=False
    )
    # the run's summary metrics, plus the hill metrics of the one cell runner (backend.sim.sweep.run_cells)
    summary = json.loads(json.dumps(direct.summary["metrics"]))
    got = cells[("baseline", 22000.0, 5.0)]
    assert {k: got[k] for k in summary} == summary
    # a steeper hill slows the heavy truck more
    assert cells[("baseline", 22000.0, 10.0)]["min_speed_kmh"] < cells[("baseline", 22000.0, 5.0)]["min_speed_kmh"]


def test_sweep_events_stream_progress_then_done(client):
    sweep_id = client.post("/api/sweeps", json=GRID | {"masses_kg": [6800, 14400, 22000]}).json()["id"]
    with client.stream("GET", f"/api/sweeps/{sweep_id}/events") as r:
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
        text = "".join(r.iter_text())
    events = parse_sse(text)
    assert events[-1][0] == "done" and events[-1][1]["status"] == "done"
    progress = [d for e, d in events if e == "progress"]
    assert progress and all(p["total"] == 6 for p in progress)
    dones = [p["done"] for p in progress]
    assert dones == sorted(dones) and dones[-1] == 6
    # after completion the stream answers at once with the final state
    with client.stream("GET", f"/api/sweeps/{sweep_id}/events") as r:
        again = parse_sse("".join(r.iter_text()))
    assert [e for e, _ in again] == ["progress", "done"]


def test_sweep_runs_in_worker_processes():
    with app_client(sweep_workers=1) as client:
        sweep_id = client.post("/api/sweeps", json=GRID | {"peak_grades_deg": [10]}).json()["id"]
        st = wait_done(client, sweep_id, timeout_s=180)
        assert st["status"] == "done", st
        pool = client.app.state.sweeps._pool
        assert pool is not None and len(pool._processes) == 1
        import os

        assert os.getpid() not in pool._processes


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (
            {"masses_kg": [10000.0] * 50, "peak_grades_deg": list(range(21)), "strategies": ["baseline", "adaptive"]},
            "strategies",
        ),  # 50 × 21 × 2 = 2100 runs
        ({"masses_kg": []}, "masses_kg"),
        ({"masses_kg": [100]}, "masses_kg.0"),
        ({"peak_grades_deg": [25]}, "peak_grades_deg.0"),
        ({"strategies": ["baseline", "baseline"]}, "strategies"),
        ({"strategies": ["eco"]}, "strategies.0"),
    ],
)
def test_invalid_grids_are_422(client, change, field):
    r = client.post("/api/sweeps", json=GRID | change)
    assert r.status_code == 422
    problems = r.json()["detail"]["problems"]
    assert any(p["field"] in (field, "") for p in problems), problems
    if "2100" in json.dumps(problems):
        assert "2000" in json.dumps(problems)


def test_too_many_runs_message_gives_the_count(client):
    r = client.post("/api/sweeps", json=GRID | {"masses_kg": [10000.0] * 100, "peak_grades_deg": list(range(21))})
    assert r.status_code == 422
    assert "2100" in detail_message(r) and "2000" in detail_message(r)


def test_unknown_references_and_flat_scenarios(client):
    assert client.post("/api/sweeps", json=GRID | {"scenario": "mars"}).status_code == 404
    assert client.post("/api/sweeps", json=GRID | {"calibration": "nobody"}).status_code == 404
    assert client.post("/api/sweeps", json=GRID | {"version": 42}).status_code == 404
    r = client.post("/api/sweeps", json=GRID | {"scenario": "estimator-flat"})
    assert r.status_code == 422 and "flat" in detail_message(r)


def test_unknown_sweep_is_404(client):
    assert client.get("/api/sweeps/424242").status_code == 404
    assert client.get("/api/sweeps/424242/events").status_code == 404
    assert "424242" in detail_message(client.get("/api/sweeps/424242"))


def test_sweep_queue_full_is_503():
    with app_client(max_active_sweeps=1) as client:
        big = GRID | {"masses_kg": [6800 + 100 * i for i in range(40)]}
        first = client.post("/api/sweeps", json=big)
        second = client.post("/api/sweeps", json=GRID)
        assert first.status_code == 202
        assert second.status_code == 503 and "queue full" in detail_message(second)
        assert second.headers["retry-after"] == "5"
