"""A gradient given over time that changes under a truck that barely moves (issue 10, item 7).

No road changes its gradient by 0.02 sin α within a metre of travel (a steep 6 % ramp over 10 m
changes 0.006 per metre), but a scenario's gradient over time does so under a standing truck. The
estimators take the road for a function of position, so the run's summary says so, with the metric
``grade_change_per_m_max_sin`` (the largest change within 1 m of travel, rolled either way).
"""

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.result import ROAD_CHANGE_PER_M_MAX_SIN, grade_change_per_metre_max
from backend.sim.scenarios import SCENARIOS, Scenario

RISING = dict(
    duration_s=40.0,
    mass_kg=15_000.0,
    pedal_t_s=(0.0, 1.0, 6.0, 15.0),
    pedal_pct=(0.0, 0.0, 30.0, 80.0),
)


def _brute_force(trace, window_m=1.0, stride=5):
    x = trace["distance_m"][::stride]
    g = trace["grade_sin"][::stride]
    rolled = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(x)))))
    best = 0.0
    for k in range(g.size):
        j = np.searchsorted(rolled, rolled[k] + window_m, side="right") - 1
        best = max(best, float(np.max(np.abs(g[k : j + 1] - g[k]))))
    return best


@pytest.mark.parametrize("scenario", ["hill-10deg", "estimator-hill", "stop-and-go"])
def test_the_metric_is_the_largest_change_within_a_metre(scenario):
    tr = simulate(scenario, seed=0).trace
    change, _ = grade_change_per_metre_max(tr)
    assert change == pytest.approx(_brute_force(tr), abs=1e-12)


def _road(result):
    """The road warnings of a run (the others name refutations of the mass)."""
    return [w for w in result.summary["warnings"] if w["code"] == "grade_over_time_under_a_standing_truck"]


def test_a_gradient_rising_over_time_under_a_standing_truck_is_flagged():
    scn = Scenario.custom(grade_t_s=(0.0, 0.01, 10.01), grade_sin=(0.0, 0.0, 0.10), **RISING)
    r = simulate(scn, seed=0)
    (w,) = _road(r)
    # the truck stands until about 3 s while the gradient rises 0.01 per second
    assert w["grade_change_sin"] == pytest.approx(r.metrics["grade_change_per_m_max_sin"], abs=1e-4)
    assert w["grade_change_sin"] > 0.03 and w["t_s"] < 1.0
    assert "over distance" in w["message"]


def test_the_same_road_over_distance_and_the_built_ins_are_not_flagged():
    over_distance = Scenario.custom(grade_x_m=(0.0, 5.0, 25.0), grade_sin=(0.0, 0.0, 0.10), **RISING)
    r = simulate(over_distance, seed=0)
    assert _road(r) == []
    assert r.metrics["grade_change_per_m_max_sin"] < ROAD_CHANGE_PER_M_MAX_SIN
    for sid in SCENARIOS:
        assert _road(simulate(sid, seed=0)) == [], sid
