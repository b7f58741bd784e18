"""The sensors of a run over REST (issue 30): a body of what differs from the defaults, recorded in the run."""

from __future__ import annotations

import numpy as np
import pytest

from backend.sim import simulate
from backend.truck.sensors import DEFAULT_SENSORS
from tests.api.conftest import HILL, detail_message, post_run


def test_a_run_without_the_inclination_sensor_records_none_and_says_so(client):
    run = post_run(client, sensors={"accel_on": False}, seed=2)
    assert run["summary"]["sensors"]["accel_on"] is False
    assert run["summary"]["sensors"]["shaft_speed_resolution_rpm"] == DEFAULT_SENSORS.shaft_speed_resolution_rpm
    tr = client.get(f"/api/simulations/{run['id']}/trace", params={"columns": "accel_meas_mps2"}).json()
    assert all(v is None for v in tr["data"]["accel_meas_mps2"])  # NaN: not known, never a number
    direct = simulate(HILL, seed=2, sensors=DEFAULT_SENSORS._replace(accel_on=False))
    assert run["summary"]["shifts"] == direct.summary["shifts"]


def test_a_sensor_field_changes_the_readings(client):
    a = post_run(client, seed=5)
    b = post_run(client, seed=5, sensors={"accel_bias_mps2": 0.2})
    cols = {"columns": "accel_meas_mps2"}
    ya = np.asarray(client.get(f"/api/simulations/{a['id']}/trace", params=cols).json()["data"]["accel_meas_mps2"])
    yb = np.asarray(client.get(f"/api/simulations/{b['id']}/trace", params=cols).json()["data"]["accel_meas_mps2"])
    assert np.median(yb - ya) == pytest.approx(0.2 - DEFAULT_SENSORS.accel_bias_mps2, abs=0.002)
    assert b["summary"]["sensors"]["accel_bias_mps2"] == 0.2


@pytest.mark.parametrize(
    "sensors, field",
    [
        ({"accel_bias_mps2": 3.0}, "accel_bias_mps2"),
        ({"accel_on": 1}, "accel_on"),
        ({"shaft_speed_delay_s": True}, "shaft_speed_delay_s"),
        ({"shaft_speed_noise_rpm": -1}, "shaft_speed_noise_rpm"),
        ({"lidar": 1}, "lidar"),
    ],
)
def test_bad_sensors_are_a_422_naming_the_field_and_store_nothing(client, sensors, field):
    before = len(client.get("/api/simulations").json())
    r = client.post("/api/simulations", json={"scenario": HILL, "sensors": sensors})
    assert r.status_code == 422, r.text
    assert field in r.text and "sensors" in r.text, detail_message(r)
    assert len(client.get("/api/simulations").json()) == before
