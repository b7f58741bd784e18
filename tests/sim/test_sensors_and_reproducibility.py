"""Sensors as the TCU sees them, seeds, and input validation."""

import numpy as np
import pytest

from backend.sim import Scenario, simulate
from backend.truck.sensors import DEFAULT_SENSORS


def test_same_seed_same_trace_other_seed_other_noise():
    a = simulate("hill-10deg", seed=3)
    b = simulate("hill-10deg", seed=3)
    c = simulate("hill-10deg", seed=4)
    for col in a.trace:
        np.testing.assert_array_equal(a.trace[col], b.trace[col])
    assert not np.array_equal(a.trace["speed_meas_kmh"], c.trace["speed_meas_kmh"])


def test_speed_sensor_noise_and_resolution():
    tr = simulate("hill-10deg", seed=1).trace
    err = tr["speed_meas_kmh"] - tr["speed_kmh"]
    sigma = DEFAULT_SENSORS.speed_noise_kmh
    assert np.std(err) == pytest.approx(np.hypot(sigma, 0.01 / np.sqrt(12)), rel=0.05)
    assert abs(np.mean(err)) < 0.005
    steps = np.round(tr["speed_meas_kmh"] / 0.01)
    np.testing.assert_allclose(tr["speed_meas_kmh"], steps * 0.01, atol=1e-9)


def test_torque_signal_is_delayed_noisy_and_quantised():
    tr = simulate("hill-10deg", seed=2).trace
    delay = int(round(DEFAULT_SENSORS.torque_delay_s / 0.01))
    err = tr["torque_meas_nm"][delay:] - tr["motor_torque_nm"][:-delay]
    assert np.std(err) == pytest.approx(np.hypot(5.0, 1 / np.sqrt(12)), rel=0.05)
    np.testing.assert_allclose(tr["torque_meas_nm"], np.round(tr["torque_meas_nm"]), atol=1e-9)
    # the undelayed comparison is much worse during torque ramps: the delay is real
    err0 = tr["torque_meas_nm"] - tr["motor_torque_nm"]
    assert np.abs(err0).max() > np.abs(err).max()


def test_noise_off_gives_ideal_measurements():
    tr = simulate("hill-10deg", noise=False).trace
    np.testing.assert_array_equal(tr["speed_meas_kmh"], tr["speed_kmh"])


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(duration_s=4000.0), "duration_s"),
        (dict(dt_s=0.5), "dt_s"),
        (dict(mass_kg=100.0), "mass_kg"),
        (dict(pedal_pct=[0.0, 120.0]), "pedal"),
        (dict(grade_t_s=[0.0, 0.0], grade_sin=[0.0, 0.1]), "grade: time must increase"),
        (dict(grade_sin=[0.0, 0.9]), "grade"),
    ],
)
def test_custom_scenario_rejects_bad_input_naming_the_field(kwargs, match):
    base = dict(
        duration_s=10.0,
        mass_kg=10_000.0,
        grade_t_s=[0.0, 5.0],
        grade_sin=[0.0, 0.05],
        pedal_t_s=[0.0, 1.0],
        pedal_pct=[0.0, 50.0],
    )
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Scenario.custom(**base)


def test_bad_strategy_and_mass_are_rejected():
    with pytest.raises(ValueError, match="strategy"):
        simulate("hill-10deg", strategy="sporty")
    with pytest.raises(ValueError, match="mass_kg"):
        simulate("hill-10deg", mass_kg=-5)


def test_trace_has_the_required_columns_of_equal_length():
    tr = simulate("hill-10deg").trace
    required = (
        "t_s speed_kmh accel_mps2 pedal_pct brake_pct gear target_gear shift_phase motor_speed_rpm "
        "motor_torque_nm grade_sin mass_kg lever_push_mm lever_select_mm valve_push_ma valve_select_ma"
    ).split()
    assert set(required) <= set(tr)
    assert {len(v) for v in tr.values()} == {6000}
    np.testing.assert_allclose(np.diff(tr["t_s"]), 0.01)
