"""The road under a mass being learnt is tested (``estimators._road_check``, issue 10, items 3 and 7).

The filter learns the mass from changes of force a road cannot mimic, for a road that changes slowly.
At the foot of a steep ramp given over distance (6 % over 10 m, as the built-in ``depot-ramp``) the road
rises within a couple of metres, during the shift or the tip-in that teaches the mass, and the filter took
the rise for mass: ``depot-ramp`` at 22 t was published 15 % off with a stated 1σ of 2.5 %, to the end
of the run. A shadow filter whose road may change fast runs beside it; the log-likelihood ratio of their
innovations tells when the speed followed a road the filter cannot, and a mass learnt just then is
refuted (not known until confirmed again).
"""

import numpy as np
import pytest

from backend.sim import simulate
from backend.tcu.calibration import from_dataset
from backend.tcu.estimators import estimate_log
from backend.tcu.measurement import measurements_from_trace
from tests.tcu.helpers import calibration as _calibration
from tests.tcu.helpers import foot_of_ramp as _foot_of_ramp
from tests.tcu.helpers import published_z as _z


@pytest.mark.parametrize(("m_kg", "seed"), [(18_000.0, 3), (26_000.0, 2)])
def test_depot_ramp_mass_taken_from_the_ramp_is_refuted(m_kg, seed):
    """Without the test the mass is published 11–15 % off, far beyond its σ, to the end of the run.
    With it, at 18 t the mass is published at 10.3 s and refuted 0.5 s later; at 26 t it is never
    published: the road test's ratio passes its threshold (21) and the fast mode's probability 0.99
    keeps the mass unknown. (At 22 t, the case before the driver saw
    the speed through ``DriverParams.speed_lag_s``, the filter alone no longer publishes in 60 s.)"""
    on, off = _calibration(), _calibration(MEST_RoadCheckLlr=0.0)
    tr = simulate("depot-ramp", mass_kg=m_kg, seed=seed, calibration=on).trace
    tr0 = simulate("depot-ramp", mass_kg=m_kg, seed=seed, calibration=off).trace
    z0 = _z(tr0)
    assert np.nanmin(z0[tr0["t_s"] > 30.0]) > 4.0
    # with it: beyond 3σ for well under a second, then not known (or known and true to its σ)
    z = _z(tr)
    assert np.sum(z > 3.0) * 0.01 <= 0.6
    assert not np.any(z[tr["t_s"] > 15.0] > 3.0)
    cal = from_dataset(on)
    log = estimate_log(measurements_from_trace(tr), cal=cal.estimator, veh=cal.vehicle)
    published = bool(np.any(tr["mass_est_valid"] > 0))
    if published:
        assert log["road_refuted"][-1] >= 1
    else:  # the road test saw the ramp (the ratio beyond its threshold) and the modes held the mass back
        assert np.nanmax(log["road_check_llr"]) > cal.estimator.road_check_llr
        assert np.nanmax(log["fast_road_prob"]) > 0.9


@pytest.mark.parametrize("m_kg, x0_m", [(14_400.0, 10.0), (10_000.0, 10.0), (18_000.0, 2.0)])
def test_foot_of_a_ramp_over_distance_ends_true_to_its_sigma(m_kg, x0_m):
    """The bench's class "foot of a hill over distance (driver)": 12 of 20 runs ended beyond 3σ (5–11 %
    off) before the test, none with it."""
    on, off = _calibration(), _calibration(MEST_RoadCheckLlr=0.0)
    worst_without = 0.0
    for seed in range(2):
        tr = simulate(_foot_of_ramp(m_kg, x0_m), seed=seed, calibration=on).trace
        end = tr["t_s"] > 20.0
        assert not np.any(_z(tr)[end] > 3.0), f"seed {seed}: published beyond 3σ at the end"
        tr0 = simulate(_foot_of_ramp(m_kg, x0_m), seed=seed, calibration=off).trace
        worst_without = max(worst_without, float(np.nanmax(_z(tr0)[tr0["t_s"] > 20.0], initial=0.0)))
    assert worst_without > 3.0, "the case needs the test (else it proves nothing)"


@pytest.mark.parametrize(
    "scenario, mass_kg, kw",
    [
        ("stop-and-go", 6_800.0, {}),
        ("stop-and-go", 22_000.0, {}),
        ("estimator-hill", 14_400.0, {}),
        ("hill-10deg", 22_000.0, {"strategy": "adaptive"}),
        ("hill-40kmh", 14_400.0, {}),
        ("delivery-stop", None, {}),
    ],
)
def test_ordinary_drives_are_not_refuted_by_the_road_test(scenario, mass_kg, kw):
    """Hills over time at the paper's rates, stops, load changes, driver launches: the road test never
    fires, and the published masses are those the filter gives without it (the road modes, which need
    the shadow, off on both sides: this tests the road test alone)."""
    on, off = _calibration(MEST_FastRoadRate_ps=0.0), _calibration(MEST_RoadCheckLlr=0.0, MEST_FastRoadRate_ps=0.0)
    cal = from_dataset(on)
    for seed in range(2):
        tr = simulate(scenario, mass_kg=mass_kg, seed=seed, calibration=on, **kw).trace
        log = estimate_log(measurements_from_trace(tr), cal=cal.estimator, veh=cal.vehicle)
        assert log["road_refuted"][-1] == 0
        tr0 = simulate(scenario, mass_kg=mass_kg, seed=seed, calibration=off, **kw).trace
        np.testing.assert_array_equal(tr["mass_est_kg"], tr0["mass_est_kg"])
