"""Energy over the API: drive-cycle scenarios, battery metrics and trace columns, the efficiency map as a
calibration parameter (an edit changes the battery energy), kWh/100 km in sweeps."""

from __future__ import annotations

import time

from backend.sim import simulate
from tests.api.conftest import post_run


def test_drive_cycle_scenarios_are_listed_with_their_source(client):
    scns = {s["id"]: s for s in client.get("/api/scenarios").json()}
    for sid in ("vecto-urban-delivery", "vecto-regional-delivery", "downhill-40kmh"):
        assert sid in scns
    desc = scns["vecto-regional-delivery"]["description"]
    assert "carculator-utils" in desc and "VECTO" in desc and "Not the WHVC" in desc
    detail = client.get("/api/scenarios/vecto-regional-delivery").json()
    assert len(detail["target_speed"]["t_s"]) == 1676 and max(detail["target_speed"]["speed_kmh"]) == 85.0


def test_descent_run_has_battery_metrics_and_trace_columns(client):
    run = post_run(client, scenario="downhill-40kmh", strategy="baseline", seed=0)
    m = run["summary"]["metrics"]
    direct = simulate("downhill-40kmh", strategy="baseline", seed=0).metrics
    for key in ("battery_energy_kwh", "kwh_per_100km", "regen_recovered_kwh", "overspeed_s", "soc_end"):
        assert m[key] == direct[key]
    assert m["regen_recovered_kwh"] > 0 and m["battery_energy_kwh"] < 0  # the descent charges the battery
    assert set(m["energy_breakdown_kwh"]) >= {
        "motor",
        "inverter",
        "driveline",
        "battery",
        "friction_brake",
        "aero",
        "rolling",
        "grade",
        "kinetic",
    }
    r = client.get(
        f"/api/simulations/{run['id']}/trace",
        params={"columns": "t_s,soc,battery_current_a,battery_power_w,motor_loss_w,limit_flags"},
    )
    assert r.status_code == 200, r.text
    tr = r.json()
    assert set(tr["columns"]) >= {"soc", "battery_current_a", "battery_power_w", "motor_loss_w", "limit_flags"}


def test_an_edited_inverter_map_changes_the_battery_energy(client):
    # paper-default is read-only: the edit goes to a copy
    assert client.post("/api/calibrations", json={"name": "energy-copy"}).status_code in (201, 409)
    ds = client.get("/api/calibrations/energy-copy/versions/1").json()["dataset"]
    p = ds["parameters"]["MOT_EffInverter"]
    assert p["kind"] == "map" and p["unit_x"] == "rpm" and p["unit_y"] == "Nm"
    worse = [[round(max(0.05, v - 0.05), 6) for v in row] for row in p["values"]]
    r = client.post(
        "/api/calibrations/energy-copy/versions",
        json={
            "base_version": 1,
            "author": "ann",
            "message": "inverter −5 points",
            "changes": {"MOT_EffInverter": {"values": worse}},
        },
    )
    assert r.status_code in (200, 201), r.text
    version = r.json()["number"]
    base = post_run(client, scenario="estimator-flat", calibration="energy-copy", version=1, noise=False)
    edit = post_run(client, scenario="estimator-flat", calibration="energy-copy", version=version, noise=False)
    mb, me = base["summary"]["metrics"], edit["summary"]["metrics"]
    assert me["energy_traction_kwh"] == mb["energy_traction_kwh"]
    assert me["battery_energy_kwh"] > 1.03 * mb["battery_energy_kwh"]


def test_sweep_cells_carry_kwh_per_100km(client):
    body = {
        "scenario": "hill-10deg",
        "masses_kg": [6800, 22000],
        "peak_grades_deg": [5],
        "strategies": ["baseline"],
        "seed": 0,
        "noise": False,
    }
    sid = client.post("/api/sweeps", json=body).json()["id"]
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        st = client.get(f"/api/sweeps/{sid}").json()
        if st["status"] in ("done", "failed"):
            break
        time.sleep(0.2)
    assert st["status"] == "done", st
    cells = st["cells"]
    values = [c["metrics"]["kwh_per_100km"] for c in cells]
    assert all(v is not None and v > 0 for v in values)
    assert values[1] > values[0] if cells[0]["mass_kg"] < cells[1]["mass_kg"] else values[0] > values[1]
