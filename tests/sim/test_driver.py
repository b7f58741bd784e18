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
