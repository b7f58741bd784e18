"""The road under a mass being learnt is tested (``model_checks.road_check``, issue 10, items 3 and 7).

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
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.measurement import measurements_from_trace
from tests.tcu.helpers import calibration as _calibration
from tests.tcu.helpers import driver_launch_on_road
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


def _replay(tr, ds):
    cal = from_dataset(ds)
    return estimate_log(measurements_from_trace(tr), cal=cal.estimator, veh=cal.vehicle)


STEP_8PCT = ((0.0, 15.0, 20.0), (0.0, 0.0, 0.08))  # a dock ramp: 0 → 8 % over 5 m from 15 m


@pytest.mark.parametrize(("m_kg", "seed"), [(20_000.0, 0), (20_000.0, 1), (20_000.0, 2), (14_400.0, 0), (14_400.0, 2)])
def test_a_fast_road_under_a_pending_shift_test_voids_the_test(m_kg, seed):
    """The 1→2 shift comes just before an 8 % ramp over 5 m; the shift test's copy learns across the ramp's
    foot and measures the mass 18 % low. Before, the road test waited for that shift test (a wrong mass
    misfits in a torque interruption as a fast road would), which then refuted the filter's right mass
    (−3 %) with the copy's: published 18–29 % off at z 10.7–18.0 to the end of the run. Now, once the
    force has settled after the shift (``RC_SHIFT_SETTLE_S``), a road the filter cannot follow refutes the
    mass and voids the copy, which learnt across it."""
    ds = _calibration()
    tr = simulate(driver_launch_on_road(m_kg, *STEP_8PCT), seed=seed, calibration=ds).trace
    log = _replay(tr, ds)
    assert log["road_refuted"][-1] >= 1
    assert log["mass_refuted"][-1] == 0, "the shift test's copy learnt across the ramp: its test is void"
    end = tr["t_s"] > 20.0
    assert np.all(tr["mass_est_valid"][end] > 0), "known again by 20 s"
    assert np.nanmax(_z(tr)[end]) <= 3.0
    assert np.nansum(_z(tr) > 3.0) * 0.01 <= 0.5


@pytest.mark.parametrize(
    ("road", "m_kg", "seed"),
    [(((0.0, 10.0, 20.0), (0.0, 0.0, -0.06)), 14_400.0, 0), (STEP_8PCT, 14_400.0, 0), (STEP_8PCT, 14_400.0, 2)],
)
def test_after_a_road_refutation_the_ramp_it_found_ends(road, m_kg, seed):
    """After the road test refuted a mass, the filter re-confirms it from the shadow's state, whose road
    load is still ramping. The ramp ends (a downhill's foot 10 m long, the dock ramp 5 m), the filter's
    extrapolated rate does not, and the mass took the difference: with ``GEST_RampEnd_m`` off it was
    re-confirmed 10 % and 29 % off, beyond 3σ to the end (z 4.7, 13.5, 10.7). With the ramp's end allowed for
    (the rate's uncertainty grows by its own estimate per 20 m), it ends within its σ or not known."""
    on, off = _calibration(), _calibration(GEST_RampEnd_m=0.0)
    scn = driver_launch_on_road(m_kg, *road)
    tr = simulate(scn, seed=seed, calibration=on).trace
    tr0 = simulate(scn, seed=seed, calibration=off).trace
    end = tr["t_s"] > 20.0
    assert np.nanmax(_z(tr0)[end]) > 4.0, "the case needs the ramp's end (else it proves nothing)"
    assert _replay(tr0, off)["road_refuted"][-1] >= 1
    assert np.nanmax(_z(tr)[end], initial=0.0) <= 3.0


def test_the_road_test_waits_for_evidence_that_is_building():
    """A 6 % ramp over 10 m from 10 m at 10 t: the road test's ratio was still rising (5.4 of its 6) when
    the 2 s after the mass last learnt ran out, so the mass learnt at the foot (+5.7 %) stayed published
    beyond 3σ for 22 s, to the end. The window now stays open while the ratio is above half its
    threshold: the mass is refuted and re-learnt, beyond 3σ for 2.5 s."""
    ds = _calibration()
    tr = simulate(driver_launch_on_road(10_000.0, (0.0, 10.0, 20.0), (0.0, 0.0, 0.06)), seed=2, calibration=ds).trace
    assert _replay(tr, ds)["road_refuted"][-1] >= 1
    assert np.nansum(_z(tr) > 3.0) * 0.01 <= 3.0
    assert np.nanmax(_z(tr)[tr["t_s"] > 20.0]) <= 3.0
