"""The filter and the road test's shadow as two modes of one estimator (interacting multiple models,
``MEST_FastRoadRate_ps``; issue 10, items 3 and 7).

The filter learns the mass for a road that changes slowly; the shadow for one that may change fast.
With the modes on, each step starts each mode's filter from the mixture of both posteriors that the
switching allows (the spread of their means included), and the fast mode's probability follows the
likelihood of the speed under each. Where the road changes under a mass being learnt (the foot of a
ramp over distance), the mass is learnt with what a fast road leaves of it, instead of published wrong
and refuted afterwards. The default rate is 0.002 per second (it keeps the paper cases within 3 s);
0.01–0.05 where routes have depot ramps and crests.
"""

import numpy as np
import pytest

from backend.sim import simulate
from backend.tcu.calibration import default_calibration, from_dataset
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.measurement import measurements_from_trace
from tests.tcu.helpers import calibration as _calibration
from tests.tcu.helpers import driver_launch_on_road
from tests.tcu.helpers import foot_of_ramp as _foot_of_ramp
from tests.tcu.helpers import published_z as _z


@pytest.mark.parametrize(("m_kg", "x0_m"), [(10_000.0, 2.0), (14_400.0, 10.0), (18_000.0, 2.0)])
def test_at_the_foot_of_a_ramp_no_mass_is_published_beyond_its_sigma(m_kg, x0_m):
    """Without the modes the mass learnt at the ramp's foot is published beyond 3σ (z 5.4–8.2 in these
    cases, until the road test refutes it); with them (0.05 per second) never, in either seed. At 22 t
    the driver's launch (speed seen through ``DriverParams.speed_lag_s``) no longer misleads the filter
    alone beyond 3σ in these seeds (z 1.7–3.7 over seeds 0–3), so it is not a case here."""
    on, off = _calibration(MEST_FastRoadRate_ps=0.05), _calibration(MEST_FastRoadRate_ps=0.0)
    worst_off = 0.0
    for seed in (0, 1):
        scn = _foot_of_ramp(m_kg, x0_m)
        z_on = _z(simulate(scn, seed=seed, calibration=on).trace)
        worst_off = max(worst_off, float(np.nanmax(_z(simulate(scn, seed=seed, calibration=off).trace))))
        assert np.nanmax(z_on) <= 3.0, (seed, np.nanmax(z_on))
    assert worst_off > 3.0, worst_off


def test_the_fast_mode_is_believed_at_a_ramp_and_not_on_the_flat():
    """At the foot of the ramp the fast mode becomes the likelier (0.93–0.95 in these runs); on the flat
    stop-and-go at 14.4 t it stays near its prior (peaks of 0.09–0.21 over seeds 0–2, above 0.2 for one
    sample; a 22 t run peaks at 0.42 as the driver lifts off at 68.6 s)."""
    cal = from_dataset(_calibration(MEST_FastRoadRate_ps=0.05))
    for seed in (0, 1):
        ramp = simulate(_foot_of_ramp(14_400.0, 10.0), seed=seed, calibration=cal).trace
        e = estimate_log(measurements_from_trace(ramp), cal=cal.estimator, veh=cal.vehicle)
        assert np.nanmax(e["fast_road_prob"]) > 0.8, seed
    flat = simulate("stop-and-go", mass_kg=14_400.0, seed=0, calibration=cal).trace
    e = estimate_log(measurements_from_trace(flat), cal=cal.estimator, veh=cal.vehicle)
    assert np.nanmax(e["fast_road_prob"]) < 0.25
    assert np.mean(e["fast_road_prob"] > 0.2) < 0.001
    # off: not computed, and the run is the filter's alone; on by default (0.002 per second)
    cal0 = from_dataset(_calibration(MEST_FastRoadRate_ps=0.0))
    off = estimate_log(measurements_from_trace(flat), cal=cal0.estimator, veh=cal0.vehicle)
    assert np.all(np.isnan(off["fast_road_prob"]))
    assert default_calibration().estimator.fast_road_rate_ps == 0.002
    assert np.isfinite(estimate_log(measurements_from_trace(flat))["fast_road_prob"]).all()


def test_at_0_01_per_second_the_paper_cases_keep_their_time():
    """The modes discount the mass by the chance of a fast road: at 0.01 per second the paper's
    estimator cases are still within 2 % by 3 s after moving (bench: 2.47 / 2.90 s, 2.42 / 2.80 s off)."""
    cal = _calibration(MEST_FastRoadRate_ps=0.01)
    for scn, m in (("estimator-hill", 6800.0), ("estimator-flat", 22000.0)):
        r = simulate(scn, mass_kg=m, seed=0, calibration=cal)
        assert r.metrics["mass_convergence_time_s"] is not None
        t_move = r.trace["t_s"][np.argmax(r.trace["speed_kmh"] > 0.5)]
        assert r.metrics["mass_convergence_time_s"] - t_move <= 3.0, (scn, r.metrics["mass_convergence_time_s"])


def _crest(m_kg, x0_m):
    """The same driver starting on 6 %; the road flattens over 10 m from ``x0_m`` (a crest, a ramp's top)."""
    return driver_launch_on_road(m_kg, (0.0, x0_m, x0_m + 10.0), (0.06, 0.06, 0.0), "crest")


def test_with_the_default_a_crest_met_in_the_first_shift_ends_true_to_its_sigma():
    """18 t, the crest ending at 12 m just as the 1→2 shift: without the modes the filter's stiff road
    carries the hill's load into the shift, and the mass ends beyond 3σ in 5 of seeds 0–5 (z 3.4–4.9),
    never refuted; with the default (0.002 per second) in 1 (seed 4, z 4.5: the residual the closing
    figures of ``docs/LAUNCH_CLASSES.md`` count)."""
    scn = _crest(18_000.0, 2.0)
    ends_off, ends_on = [], []
    for seed in range(6):
        tr_off = simulate(scn, seed=seed, calibration=_calibration(MEST_FastRoadRate_ps=0.0)).trace
        tr = simulate(scn, seed=seed).trace
        last = tr["t_s"] > tr["t_s"][-1] - 10.0
        ends_off.append(float(np.nanmin(_z(tr_off)[last])))
        ends_on.append(float(np.nanmax(_z(tr)[last], initial=0.0)))
    assert sum(z > 3.0 for z in ends_off) >= 4, ends_off
    assert sum(z > 3.0 for z in ends_on) <= 1, ends_on


@pytest.mark.parametrize("m_kg", [10_000.0, 14_400.0])
def test_the_gradients_band_widens_with_the_fast_modes_probability(m_kg):
    """The published gradient's 1σ is the second moment about the slow mode's gradient under both
    modes, (1 − μ)·σ_slow² + μ·(σ_fast² + (g_fast − g_slow)²): at the foot of a 6 % ramp over 10 m, as the
    fast mode gains probability, the band widens where the slow mode's lags the road. Against the slow
    mode's own σ (``grade_model_std_slow_sin``), over seeds 0–2: never narrower, wider where μ > 0.5, and
    fewer published samples beyond 3σ (10 t: 4.4 → 3.8 %, 14.4 t: 0.9 → 0.2 %, with the slow mode's lag
    counted too: the next test)."""
    cal = default_calibration()
    beyond_pub = beyond_slow = n_fast = 0
    for seed in range(3):
        tr = simulate(driver_launch_on_road(m_kg, (0.0, 10.0, 20.0), (0.0, 0.0, 0.06)), seed=seed).trace
        log = estimate_log(measurements_from_trace(tr), cal=cal.estimator, veh=cal.vehicle)
        v = tr["grade_sin_est_valid"] > 0
        sd_pub, sd_slow = tr["grade_sin_est_std"][v], log["grade_model_std_slow_sin"][v]
        np.testing.assert_allclose(log["grade_model_std_sin"][v], sd_pub)  # the replay is the run
        assert np.all(sd_pub >= sd_slow * (1.0 - 1e-12))
        fast = log["fast_road_prob"][v] > 0.5
        assert np.all(sd_pub[fast] > sd_slow[fast])
        n_fast += int(np.sum(fast))
        e = np.abs(tr["grade_sin_est"] - tr["grade_sin"])[v]
        beyond_pub += int(np.sum(e > 3.0 * sd_pub))
        beyond_slow += int(np.sum(e > 3.0 * sd_slow))
    assert n_fast > 0, "the case needs the fast mode (else it proves nothing)"
    assert beyond_pub <= 0.95 * beyond_slow, (beyond_pub, beyond_slow)


@pytest.mark.parametrize("grade_sin", [-0.06, 0.06])
def test_the_gradients_band_counts_the_slow_modes_lag_at_a_kink(grade_sin):
    """Under the slow mode the band counts its lag: b² = max((g_fast − g_slow)² − (σ_fast² − σ_slow²), 0),
    the squared difference of the two modes beyond what a road the slow mode follows leaves, through a
    0.1 s low-pass (``grade_model_lag_sin``). At the foot of a ±6 % ramp over 10 m (a driver, 6.8 / 10 / 14.4 t, seeds
    0–2): the band is at least the slow mode's second moment (1 − μ)·(σ_slow² + b²); the lag is found on
    the ramp in every run; on the steady grade far beyond it the band is the slow mode's in most samples;
    and fewer published samples lie beyond 3σ than before the term (downhill 6.0 → 4.0 %, uphill
    4.0 → 2.3 %)."""
    cal = default_calibration()
    beyond = published = steady = 0
    for m_kg in (6800.0, 10_000.0, 14_400.0):
        for seed in range(3):
            tr = simulate(driver_launch_on_road(m_kg, (0.0, 10.0, 20.0), (0.0, 0.0, grade_sin)), seed=seed).trace
            log = estimate_log(measurements_from_trace(tr), cal=cal.estimator, veh=cal.vehicle)
            v = tr["grade_sin_est_valid"] > 0
            sd_pub, sd_slow = tr["grade_sin_est_std"][v], log["grade_model_std_slow_sin"][v]
            lag, mu, x = log["grade_model_lag_sin"][v], log["fast_road_prob"][v], tr["distance_m"][v]
            assert np.all(np.isfinite(lag)) and np.all(lag >= 0.0)
            assert np.all(sd_pub**2 >= (1.0 - mu) * (sd_slow**2 + lag**2) * (1.0 - 1e-9))
            # (on the ramp, the band it widens may pass GEST_OutputStd_sin: unpublished, still computed)
            lag_all, sd_slow_all, x_all = log["grade_model_lag_sin"], log["grade_model_std_slow_sin"], tr["distance_m"]
            ramp = (x_all >= 10.0) & (x_all <= 30.0) & np.isfinite(lag_all) & np.isfinite(sd_slow_all)
            assert np.any(lag_all[ramp] > 2.0 * sd_slow_all[ramp]), (m_kg, seed)
            far = x > 40.0
            if far.sum() >= 100:  # (a run may leave it unpublished there: a mass refuted at the ramp)
                assert np.mean(sd_pub[far] <= 1.05 * sd_slow[far]) >= 0.9, (m_kg, seed)
                steady += 1
            e = np.abs(tr["grade_sin_est"] - tr["grade_sin"])[v]
            beyond += int(np.sum(e > 3.0 * sd_pub))
            published += int(v.sum())
    assert steady >= 5
    assert beyond / published <= (0.045 if grade_sin < 0 else 0.027), beyond / published


def test_the_published_mass_counts_its_lag_behind_the_fast_mode():
    """The published mass's σ counts its difference from the fast road mode's mass beyond the noise of
    that difference (``mass_lag_rel``): where a crest met in the tip-in after the 1→2 shift (5 % → 0 over
    5 m from 15 m, 14 t) taught the filter 6–7 % too little at a stated 0.9 %, the band now holds most of
    it (largest z 6.2–7.9 before, seeds 0–2); on the flat, where both modes agree, it adds nothing."""
    cal = default_calibration()
    for road, bound in ((((0.0, 15.0, 20.0), (0.05, 0.05, 0.0)), 5.0), (((0.0,), (0.0,)), 3.0)):
        lag_seen = False
        for seed in range(3):
            tr = simulate(driver_launch_on_road(14_000.0, *road), seed=seed).trace
            log = estimate_log(measurements_from_trace(tr), cal=cal.estimator, veh=cal.vehicle)
            v = tr["mass_est_valid"] > 0
            lag, rel = log["mass_lag_rel"][v], log["mass_published_rel_std"][v]
            np.testing.assert_allclose(tr["mass_est_std_kg"][v], tr["mass_est_kg"][v] * rel)
            assert np.all(rel >= lag)
            assert np.nanmax(_z(tr)) <= bound, (road, seed, np.nanmax(_z(tr)))
            if len(road[0]) == 1:
                assert np.all(lag == 0.0)
            lag_seen |= bool(np.any(lag > 0.02))
        assert lag_seen or len(road[0]) == 1
