"""The speed-following driver: tracking, stops, integral action, and what it shows of the strategies."""

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.driver import DEFAULT_DRIVER
from backend.sim.scenarios import Scenario, get_scenario
from backend.truck.vehicle import PAPER_VEHICLE


def _flat_hold(speed_kmh: float, mass_kg: float) -> Scenario:
    return Scenario.custom(
        duration_s=80.0,
        mass_kg=mass_kg,
        grade_t_s=(0.0,),
        grade_sin=(0.0,),
        target_t_s=(0.0, 2.0, 30.0),
        target_speed_kmh=(0.0, 0.0, speed_kmh),
    )


def test_stop_and_go_is_followed_and_the_truck_is_held_at_the_stops():
    r = simulate("stop-and-go", seed=3)
    tr, m = r.trace, r.metrics
    assert m["speed_error_rms_kmh"] < 1.0
    assert m["speed_error_max_kmh"] < 3.5
    t = tr["t_s"]
    for lo, hi in ((42.0, 45.5), (123.0, 130.0)):  # the two stops (the driver lifts off the brake at the end)
        sel = (t >= lo) & (t < hi)
        assert np.all(tr["speed_kmh"][sel] < 0.5)
        assert np.all(tr["brake_pct"][sel] > 0.0)
    # never throttle and brake at once
    assert not np.any((tr["pedal_pct"] > 0.0) & (tr["brake_pct"] > 0.0))
    # it goes through the gears on the way up to 50 km/h and back down at the stops
    ups = [s for s in r.summary["shifts"] if s["to_gear"] > s["from_gear"]]
    downs = [s for s in r.summary["shifts"] if s["to_gear"] < s["from_gear"]]
    assert len(ups) >= 4 and len(downs) >= 4


@pytest.mark.parametrize("mass_kg", [6800.0, 22000.0])
def test_integral_action_removes_the_steady_speed_error(mass_kg):
    tr = simulate(_flat_hold(50.0, mass_kg), seed=1).trace
    late = tr["t_s"] > 60.0
    assert abs(np.mean(tr["speed_kmh"][late]) - 50.0) < 0.3
    # the pedal it settles at delivers the road load: rolling resistance plus drag at 50 km/h
    v = 50.0 / 3.6
    load_n = (
        mass_kg * 9.81 * PAPER_VEHICLE.roll_coeff
        + 0.5 * PAPER_VEHICLE.air_density_kgpm3 * PAPER_VEHICLE.drag_coeff * PAPER_VEHICLE.frontal_area_m2 * v * v
    )
    assert np.mean(tr["wheel_force_n"][late]) == pytest.approx(load_n, rel=0.05)


def test_the_adaptive_strategy_holds_40_kmh_up_the_hill_better_than_the_baseline():
    base = simulate("hill-40kmh", strategy="baseline").metrics
    adap = simulate("hill-40kmh", strategy="adaptive").metrics
    assert adap["min_speed_kmh"] > base["min_speed_kmh"]
    assert adap["speed_error_rms_kmh"] < base["speed_error_rms_kmh"]
    assert adap["hunting_count"] == 0


def test_pedal_scenarios_ignore_the_driver_and_have_no_target_column():
    a = simulate("hill-10deg")
    b = simulate("hill-10deg", driver=DEFAULT_DRIVER._replace(kp_pct_per_kmh=1.0))
    np.testing.assert_array_equal(a.trace["speed_kmh"], b.trace["speed_kmh"])
    assert "target_speed_kmh" not in a.trace and "speed_error_rms_kmh" not in a.metrics


def test_bad_target_speed_is_rejected_naming_the_field():
    with pytest.raises(ValueError, match="target_speed"):
        Scenario.custom(
            duration_s=10.0,
            mass_kg=10000.0,
            grade_t_s=(0.0,),
            grade_sin=(0.0,),
            target_t_s=(0.0,),
            target_speed_kmh=(-1.0,),
        )
    with pytest.raises(ValueError, match="target_speed"):
        Scenario.custom(duration_s=10.0, mass_kg=10000.0, grade_t_s=(0.0,), grade_sin=(0.0,), target_t_s=(0.0,))
    assert get_scenario("stop-and-go").target_speed is not None


def test_a_stop_between_a_downshift_and_the_next_upshift_is_not_hunting():
    from backend.sim.result import hunting_count

    r = simulate("stop-and-go", seed=0)
    # 2→1 while stopping at 40 s, 1→2 after driving off again at 50 s: 11 s apart, inside the window
    pair = [s for s in r.shifts if 36.0 < s.t_s < 55.0]
    assert [(s.from_gear, s.to_gear) for s in pair] == [(2, 1), (1, 2)]
    assert hunting_count(pair) == 1
    assert hunting_count(pair, trace=r.trace) == 0
    assert hunting_count(r.shifts, trace=r.trace) == r.metrics["hunting_count"]
    assert simulate("hill-10deg").metrics["hunting_count"] == 2  # the paper's hunting on the hill still counts


def _pedal_travel_pct_s(tr, t0_s):
    """Mean pedal travel per second after ``t0_s``, %/s."""
    sel = tr["t_s"] > t0_s
    return float(np.mean(np.abs(np.diff(tr["pedal_pct"][sel]))) / 0.01)


def test_the_driver_does_not_answer_the_speed_sensors_noise():
    """Holding 50 km/h on the flat, the pedal travels 2.6 %/s: the driver sees the speed through a
    0.3 s lag (speedometer and perception). The driver who answered the raw measured speed worked the
    pedal 33 times as much (87 %/s), at the sensor's noise, so that the torque it asked carried it."""
    scn = _flat_hold(50.0, 14_400.0)
    human = simulate(scn, seed=2).trace
    robot = simulate(scn, seed=2, driver=DEFAULT_DRIVER._replace(speed_lag_s=0.0)).trace
    assert DEFAULT_DRIVER.speed_lag_s == 0.3
    assert _pedal_travel_pct_s(human, 40.0) < 3.0
    assert _pedal_travel_pct_s(robot, 40.0) > 10.0 * _pedal_travel_pct_s(human, 40.0)
    # and it still holds the speed
    late = human["t_s"] > 60.0
    assert abs(np.mean(human["speed_kmh"][late]) - 50.0) < 0.3


def test_on_a_long_downhill_the_brake_is_held_not_pumped():
    """``downhill-40kmh`` on the −4° stretch (37–133 s), from 10 s into it: the driver keeps the brake
    on and modulates it (10.6–20 %, within what regeneration takes), as a driver does; the brake's
    deadband only delays the first application. Before, the deadband let go of the brake whenever the
    speed came back within 0.8 km/h of the target: a cycle of coasting and braking hard (50–60 %)
    every 3 s, and with the lagged driver the friction brake took 1.47 kWh."""
    r = simulate("downhill-40kmh", seed=0)
    tr = r.trace
    hill = tr["grade_sin"] < -0.05
    t_in = tr["t_s"][np.argmax(hill)]
    steady = hill & (tr["t_s"] > t_in + 10.0)
    assert np.sum(steady) * 0.01 > 60.0
    braking = tr["brake_pct"][steady] > 0.0
    assert np.all(braking)
    assert r.metrics["speed_error_rms_kmh"] < 1.0
    assert r.metrics["energy_breakdown_kwh"]["friction_brake"] < 0.05


@pytest.mark.parametrize("bad", [-0.1, float("nan"), 20.0])
def test_a_bad_speed_lag_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match="driver.speed_lag_s"):
        simulate("stop-and-go", driver=DEFAULT_DRIVER._replace(speed_lag_s=bad))
