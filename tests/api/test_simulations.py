"""POST/GET /api/simulations and the trace exports (JSON, CSV, MDF4 read back with asammdf)."""

from __future__ import annotations

import asyncio
import csv
import io
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import numpy as np
import pytest
from asammdf import MDF
from sqlmodel import Session

from backend.sim import get_scenario, simulate
from tests.api.conftest import HILL, app_client, detail_message, post_run, token_for


def trace_of(client, run_id: int, columns: str | None = None) -> dict:
    params = {"columns": columns} if columns else {}
    r = client.get(f"/api/simulations/{run_id}/trace", params=params)
    assert r.status_code == 200, r.text
    return r.json()


# ------------------------------------------------------------------ creation and reproducibility
def test_hill_run_matches_the_simulator_called_directly(client):
    run = post_run(client, strategy="baseline", seed=3)
    assert run["scenario"] == HILL and run["calibration"] == "paper-default" and run["version"] == 1
    assert run["seed"] == 3 and run["noise"] is True and run["strategy"] == "baseline"
    assert run["mass_kg"] == 22000.0  # the scenario's default mass, recorded explicitly

    direct = simulate(get_scenario(HILL), strategy="baseline", seed=3, noise=True)
    assert run["summary"]["shifts"] == direct.summary["shifts"]
    assert run["summary"]["metrics"] == direct.summary["metrics"]

    tr = trace_of(client, run["id"])
    assert tr["columns"][0] == "t_s" and set(tr["columns"]) == set(direct.trace)
    for name in ("t_s", "speed_kmh", "gear", "motor_torque_nm", "grade_sin"):
        np.testing.assert_allclose(
            np.asarray(tr["data"][name], dtype=float), direct.trace[name], rtol=2e-7, atol=1e-6, err_msg=name
        )


def test_same_request_gives_the_identical_trace_and_another_seed_does_not(client):
    a = post_run(client, seed=11)
    b = post_run(client, seed=11)
    c = post_run(client, seed=12)
    assert a["id"] != b["id"]
    ra = client.get(f"/api/simulations/{a['id']}/trace", params={"format": "csv"})
    rb = client.get(f"/api/simulations/{b['id']}/trace", params={"format": "csv"})
    assert ra.content == rb.content
    assert a["summary"] == b["summary"]
    sa = np.asarray(trace_of(client, a["id"], "speed_meas_kmh")["data"]["speed_meas_kmh"])
    sc = np.asarray(trace_of(client, c["id"], "speed_meas_kmh")["data"]["speed_meas_kmh"])
    assert not np.array_equal(sa, sc)  # the seed drives the sensor noise


def test_run_records_the_exact_calibration_version(fresh_client):
    from calib_store import repository

    client = fresh_client
    v1 = post_run(client, seed=5)
    engine = client.app.state.engine
    with Session(engine) as s:
        _, ds = repository.get_version(s, "paper-default", 1)
        later = [v + 12.0 for v in ds.parameters["SHFT_Up12_kmh"].values]
        repository.create_version(
            s,
            "paper-default",
            base_version=1,
            author="test",
            message="later 1→2 upshift",
            changes={"SHFT_Up12_kmh": {"values": later}},
        )
    head = post_run(client, seed=5)  # no version given: the new head
    assert head["version"] == 2 and head["calibration_hash"] != v1["calibration_hash"]
    first_up = [s_["t_s"] for s_ in head["summary"]["shifts"] if s_["from_gear"] == 1]
    first_up_v1 = [s_["t_s"] for s_ in v1["summary"]["shifts"] if s_["from_gear"] == 1]
    assert first_up[0] > first_up_v1[0]  # a later 1→2 line shifts later

    again = post_run(client, seed=5, version=1)  # re-run of the old version after the head moved
    assert again["version"] == 1 and again["calibration_hash"] == v1["calibration_hash"]
    assert again["summary"] == v1["summary"]
    assert trace_of(client, again["id"])["data"] == trace_of(client, v1["id"])["data"]


def test_custom_scenario_is_run_and_stored_as_given(client):
    custom = {
        "title": "flat launch",
        "duration_s": 20,
        "dt_s": 0.02,
        "mass_kg": 10000,
        "grade": {"t_s": [0], "grade_sin": [0]},
        "pedal": {"t_s": [0, 1], "pedal_pct": [0, 60]},
        "brake": {"t_s": [0], "brake_pct": [0]},
    }
    run = post_run(client, scenario=custom, noise=False)
    assert run["scenario"]["title"] == "flat launch" and run["scenario"]["dt_s"] == 0.02
    assert run["mass_kg"] == 10000.0
    tr = trace_of(client, run["id"], "speed_kmh")
    t = np.asarray(tr["data"]["t_s"])
    assert t.size == 1000 and t[1] - t[0] == pytest.approx(0.02)
    assert tr["data"]["speed_kmh"][-1] > 10.0  # it drove off
    got = client.get(f"/api/simulations/{run['id']}").json()
    assert got == run


def test_target_speed_scenario_is_driven_by_the_speed_following_driver(client):
    custom = {
        "title": "hold 40 km/h",
        "duration_s": 60,
        "mass_kg": 14400,
        "grade": {"t_s": [0, 30, 40], "grade_sin": [0, 0, 0.03]},
        "target_speed": {"t_s": [0, 2, 20], "speed_kmh": [0, 0, 40]},
    }
    run = post_run(client, scenario=custom, noise=True)
    assert run["scenario"]["target_speed"] == custom["target_speed"]
    m = run["summary"]["metrics"]
    assert m["speed_error_rms_kmh"] < 1.5 and m["speed_error_max_kmh"] < 5.0
    tr = trace_of(client, run["id"], "speed_kmh,target_speed_kmh,pedal_pct")
    v = np.asarray(tr["data"]["speed_kmh"])
    target = np.asarray(tr["data"]["target_speed_kmh"])
    t = np.asarray(tr["data"]["t_s"])
    assert target[-1] == 40.0
    assert abs(np.mean(v[t > 45] - 40.0)) < 0.5  # holds 40 km/h up the 3 % ramp
    pedal = np.asarray(tr["data"]["pedal_pct"])
    assert np.mean(pedal[t > 45]) > np.mean(pedal[(t > 25) & (t < 30)]) + 5  # more pedal on the ramp


def test_builtin_speed_following_scenario_lists_its_target_speed(client):
    d = client.get("/api/scenarios/stop-and-go").json()
    assert d["target_speed"]["speed_kmh"][0] == 0.0 and max(d["target_speed"]["speed_kmh"]) == 50.0
    assert client.get("/api/scenarios/hill-10deg").json()["target_speed"] is None


def test_mass_override_is_used(client):
    light = post_run(client, mass_kg=6800, seed=0, noise=False)
    heavy = post_run(client, mass_kg=22000, seed=0, noise=False)
    assert light["mass_kg"] == 6800.0
    # the light truck climbs the 10° hill faster
    assert light["summary"]["metrics"]["distance_m"] > heavy["summary"]["metrics"]["distance_m"]


# ------------------------------------------------------------------ validation and errors
BAD_CUSTOM = [
    ({"duration_s": 3601}, "scenario.duration_s"),
    ({"dt_s": 0.0005}, "scenario.dt_s"),
    ({"dt_s": 0.2}, "scenario.dt_s"),
    ({"mass_kg": 500}, "scenario.mass_kg"),
    ({"grade": {"t_s": [0, 10], "grade_sin": [0, 0.5]}}, "scenario.grade.grade_sin.1"),
    ({"grade": {"t_s": [0, 10, 5], "grade_sin": [0, 0, 0]}}, "scenario.grade.t_s"),
    ({"pedal": {"t_s": [0], "pedal_pct": [120]}}, "scenario.pedal.pedal_pct.0"),
    ({"pedal": {"t_s": [0, 1], "pedal_pct": [10]}}, "scenario.pedal"),
    ({"duration_s": 3600, "dt_s": 0.001}, "scenario"),  # 3.6 million steps
    ({"duration_s": 0.001, "dt_s": 0.01}, "scenario"),  # not a single step
    ({"pedal": None}, "scenario"),  # neither a pedal profile nor a target speed
    ({"target_speed": {"t_s": [0, 5], "speed_kmh": [0, 30]}}, "scenario"),  # both: the driver or the pedal
    ({"pedal": None, "target_speed": {"t_s": [0], "speed_kmh": [-5]}}, "scenario.target_speed.speed_kmh.0"),
    ({"pedal": None, "target_speed": {"t_s": [0], "speed_kmh": [200]}}, "scenario.target_speed.speed_kmh.0"),
]


@pytest.mark.parametrize(("change", "field"), BAD_CUSTOM)
def test_invalid_custom_scenario_is_422_naming_the_field(client, change, field):
    custom = {
        "duration_s": 20,
        "dt_s": 0.01,
        "mass_kg": 10000,
        "grade": {"t_s": [0], "grade_sin": [0]},
        "pedal": {"t_s": [0], "pedal_pct": [50]},
    } | change
    r = client.post("/api/simulations", json={"scenario": custom})
    assert r.status_code == 422
    fields = [p["field"] for p in r.json()["detail"]["problems"]]
    assert field in fields, fields
    assert detail_message(r).startswith(field.split(".")[0])


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"mass_kg": 70000}, "mass_kg"),
        ({"strategy": "sporty"}, "strategy"),
        ({"seed": -1}, "seed"),
        ({"version": 0}, "version"),
        ({"scenario": 5}, "scenario"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_invalid_request_fields_are_422(client, body, field):
    r = client.post("/api/simulations", json={"scenario": HILL} | body)
    assert r.status_code == 422
    assert any(p["field"] == field for p in r.json()["detail"]["problems"]), r.json()


@pytest.mark.parametrize(
    ("body", "words"),
    [
        ({"scenario": "no-such-hill"}, ["no-such-hill", "hill-10deg"]),
        ({"calibration": "nobody"}, ["nobody"]),
        ({"version": 99}, ["99"]),
    ],
)
def test_unknown_references_are_404(client, body, words):
    r = client.post("/api/simulations", json={"scenario": HILL} | body)
    assert r.status_code == 404
    msg = detail_message(r)
    for w in words:
        assert w in msg


def test_unknown_run_is_404_and_bad_id_422(client):
    assert client.get("/api/simulations/987654").status_code == 404
    assert "987654" in detail_message(client.get("/api/simulations/987654/trace"))
    assert client.get("/api/simulations/abc").status_code == 422


def test_oversized_body_is_413():
    with app_client(max_upload_bytes=4096) as c:
        big = {
            "scenario": {
                "duration_s": 10,
                "mass_kg": 10000,
                "grade": {"t_s": list(range(1000)), "grade_sin": [0.0] * 1000},
                "pedal": {"t_s": [0], "pedal_pct": [50]},
            }
        }
        r = c.post("/api/simulations", json=big)
        assert r.status_code == 413
        assert r.json()["detail"]


def test_queue_full_is_503_with_retry_after(tmp_path):
    """More concurrent requests than the queue admits: the excess is refused with 503, the rest run."""
    from backend.main import create_app
    from backend.settings import Settings

    app = create_app(
        Settings(
            database_url=f"sqlite:///{tmp_path / 'q.sqlite3'}",
            warm_up=False,
            sweep_workers=0,
            sim_processes=0,
            max_queued_simulations=2,
            sim_threads=1,
        )
    )

    async def scenario():
        async with app.router.lifespan_context(app):
            transport = httpx.ASGITransport(app=app)
            auth = {"Authorization": f"Bearer {token_for(app, 'ann')}"}
            async with httpx.AsyncClient(transport=transport, base_url="http://testserver", headers=auth) as c:
                body = {"scenario": HILL, "noise": False}
                return await asyncio.gather(*(c.post("/api/simulations", json=body) for _ in range(8)))

    answers = asyncio.run(scenario())
    codes = sorted(r.status_code for r in answers)
    assert codes.count(201) >= 2 and codes.count(503) >= 1 and set(codes) <= {201, 503}, codes
    refused = next(r for r in answers if r.status_code == 503)
    assert refused.headers["retry-after"] == "1"
    assert "queue full" in refused.json()["detail"]


def test_simulations_in_worker_processes_match_and_survive_a_dead_worker():
    import os
    import signal

    with app_client(sim_processes=1) as c:
        a = post_run(c, seed=21)
        tr = trace_of(c, a["id"], "speed_kmh,gear")
        direct = simulate(get_scenario(HILL), seed=21)
        assert a["summary"]["metrics"] == direct.summary["metrics"]
        np.testing.assert_allclose(tr["data"]["speed_kmh"], direct.trace["speed_kmh"], rtol=2e-7, atol=1e-6)

        runner = c.app.state.runner
        (worker_pid,) = runner.worker_pids
        assert worker_pid != os.getpid()

        # a worker killed while idle is replaced before the next request needs it
        os.kill(worker_pid, signal.SIGKILL)
        deadline = time.monotonic() + 30
        while (runner.worker_pids in ([], [worker_pid])) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert runner.worker_pids and runner.worker_pids != [worker_pid]
        assert post_run(c, seed=22)["summary"]["metrics"]

        # a worker killed in the middle of a run: that request gets 503, the next one is served
        (worker_pid,) = runner.worker_pids
        long_run = {
            "scenario": {
                "duration_s": 3600,
                "dt_s": 0.01,
                "mass_kg": 10000,
                "grade": {"t_s": [0], "grade_sin": [0]},
                "pedal": {"t_s": [0], "pedal_pct": [30]},
            }
        }
        with ThreadPoolExecutor(1) as ex:
            pending = ex.submit(c.post, "/api/simulations", json=long_run)
            while runner._pool.busy == 0 and time.monotonic() < deadline + 30:
                time.sleep(0.01)
            os.kill(worker_pid, signal.SIGKILL)
            refused = pending.result(timeout=60)
        assert refused.status_code == 503, refused.text
        assert "died" in refused.json()["detail"] and refused.headers["retry-after"] == "1"
        assert post_run(c, seed=23)["id"]


# ------------------------------------------------------------------ listing
def test_list_filters_by_calibration_and_version_newest_first(fresh_client):
    client = fresh_client
    ids = [post_run(client, seed=i, noise=False)["id"] for i in range(3)]
    listed = client.get("/api/simulations").json()
    assert [r["id"] for r in listed] == ids[::-1]
    assert all("summary" in r for r in listed)
    assert [r["id"] for r in client.get("/api/simulations", params={"limit": 2}).json()] == ids[:0:-1]
    assert client.get("/api/simulations", params={"calibration": "paper-default", "version": 1}).json()
    assert client.get("/api/simulations", params={"version": 2}).json() == []
    assert client.get("/api/simulations", params={"calibration": "other"}).json() == []
    assert client.get("/api/simulations", params={"limit": 0}).status_code == 422


# ------------------------------------------------------------------ trace exports
def test_trace_json_column_selection(client):
    run = post_run(client, seed=1)
    tr = trace_of(client, run["id"], "gear,speed_kmh")
    assert tr["columns"] == ["t_s", "gear", "speed_kmh"]
    assert tr["units"]["speed_kmh"] == "km/h" and tr["units"]["t_s"] == "s"
    assert tr["n"] == len(tr["data"]["t_s"]) == 6000
    assert set(tr["data"]["gear"]) <= {1, 2, 3}
    r = client.get(f"/api/simulations/{run['id']}/trace", params={"columns": "speed_kmh,warp_factor"})
    assert r.status_code == 422 and "warp_factor" in detail_message(r)
    assert client.get(f"/api/simulations/{run['id']}/trace", params={"format": "xlsx"}).status_code == 422


def test_trace_csv_round_trips_through_the_csv_module(client):
    run = post_run(client, seed=2)
    js = trace_of(client, run["id"], "speed_kmh,gear")
    r = client.get(f"/api/simulations/{run['id']}/trace", params={"format": "csv", "columns": "speed_kmh,gear"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert f"run_{run['id']}.csv" in r.headers["content-disposition"]
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0] == ["t_s", "speed_kmh", "gear"]
    body = np.asarray(rows[1:], dtype=float)
    assert body.shape == (6000, 3)
    np.testing.assert_array_equal(body[:, 1], np.asarray(js["data"]["speed_kmh"]))
    np.testing.assert_array_equal(body[:, 2], np.asarray(js["data"]["gear"]))


def test_trace_mf4_is_readable_with_asammdf(client):
    run = post_run(client, seed=4)
    js = trace_of(client, run["id"])
    r = client.get(f"/api/simulations/{run['id']}/trace", params={"format": "mf4"})
    assert r.status_code == 200 and f"run_{run['id']}.mf4" in r.headers["content-disposition"]
    assert r.content[:8] == b"MDF     "
    mdf = MDF(io.BytesIO(r.content))
    assert mdf.version.startswith("4.")
    speed = mdf.get("speed_kmh")
    assert speed.unit == "km/h"
    np.testing.assert_allclose(speed.timestamps, js["data"]["t_s"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(speed.samples, js["data"]["speed_kmh"], rtol=1e-6)
    np.testing.assert_array_equal(mdf.get("gear").samples, js["data"]["gear"])
    assert mdf.get("motor_torque_nm").unit == "Nm"
    assert f"run {run['id']}" in mdf.header.comment
    names = {ch.name for group in mdf.groups for ch in group.channels}
    assert set(js["columns"]) - {"t_s"} <= names


def test_stored_trace_is_compact(client):
    run = post_run(client, seed=6)
    tr = trace_of(client, run["id"])
    raw_float64 = 8 * tr["n"] * len(tr["columns"])
    assert 0 < run["trace_bytes"] < raw_float64 / 4, (run["trace_bytes"], raw_float64)


def test_oversized_chunked_body_is_413():
    with app_client(max_upload_bytes=4096) as c:

        def chunks():
            for _ in range(10):
                yield b'{"scenario": "' + b"x" * 1000

        r = c.post("/api/simulations", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413
        assert "4096" in r.json()["detail"]
