"""The relaunch after a load change at a stop (issue 10, item 4): the road under the stopped truck is
held, the mass is re-learnt from the relaunch, and what is published after it is right — on the flat,
on a grade, after braking onto a ramp, and for an unloading far beyond the relaunch prior."""

import dataclasses

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.scenarios import Scenario, get_scenario
from backend.tcu.calibration import default_calibration
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.measurement import measurements_from_trace

RELAUNCH_S = 47.0


def _stop_with_load_change(m0, m1, grade_t_s=(0.0,), grade_sin=(0.0,)):
    """0→30 km/h, braked stop at 27 s, the load changes at 37 s, relaunch 0→40 km/h at 47 s."""
    return Scenario.custom(
        duration_s=75.0,
        mass_kg=m0,
        grade_t_s=grade_t_s,
        grade_sin=grade_sin,
        target_t_s=(0.0, 2.0, 14.0, 20.0, 27.0, 47.0, 61.0, 75.0),
        target_speed_kmh=(0.0, 0.0, 30.0, 30.0, 0.0, 0.0, 40.0, 40.0),
        load_changes=((37.0, m1),),
    )


def _after_relaunch(tr, m_new):
    t = tr["t_s"]
    mk = (t > RELAUNCH_S) & (tr["mass_est_valid"] > 0)
    gk = (t > RELAUNCH_S) & (tr["grade_sin_est_valid"] > 0)
    m_err = np.abs(tr["mass_est_kg"][mk] - m_new) / m_new
    g_err = np.abs(tr["grade_sin_est"][gk] - tr["grade_sin"][gk])
    return m_err, g_err


@pytest.mark.parametrize(
    ("m0", "m1", "grade_t_s", "grade_sin"),
    [
        (22000.0, 8000.0, (0.0,), (0.05,)),  # unloaded on a 5 % grade
        (8000.0, 22000.0, (0.0,), (0.05,)),  # loaded on a 5 % grade
        (22000.0, 8000.0, (0.0, 21.0, 26.0), (0.0, 0.0, 0.03)),  # braked onto a 3 % ramp, then unloaded
        (8000.0, 22000.0, (0.0, 21.0, 26.0), (0.0, 0.0, 0.03)),
    ],
)
def test_a_load_change_on_a_grade_is_relearnt_and_the_grade_stays_right(m0, m1, grade_t_s, grade_sin):
    """The road load per unit of the truck's mass is what the stop holds, not ``w = ℓ·m/(m + m_rot)``
    (which changes with the load through the rotating masses: 0.1 m/s² on a 5 % grade for 22 → 8 t in
    1st gear); the braking's share in its uncertainty (brake gain, mass) is counted. So what is
    published after the relaunch is the new mass within 3 % and the gradient within 0.008 sin α,
    and the mass is re-learnt by the first upshift."""
    scn = _stop_with_load_change(m0, m1, grade_t_s, grade_sin)
    for seed in (0, 1, 2):
        r = simulate(scn, seed=seed)
        m_err, g_err = _after_relaunch(r.trace, m1)
        assert m_err.size and m_err.max() <= 0.03, (seed, m_err.max())
        assert g_err.size and g_err.max() <= 0.008, (seed, g_err.max())
        relearn = r.metrics["mass_relearn_s"][0]
        assert relearn is not None and relearn <= 10.0, (seed, r.metrics)


def test_an_unloading_far_beyond_the_relaunch_prior_is_published_again():
    """28 t → 4.5 t: the largest force seen was the 28 t truck's; it no longer sets the publication
    threshold of the new, light truck (which was then never published again)."""
    scn = dataclasses.replace(get_scenario("delivery-stop"), mass_kg=28000.0, load_changes=((37.0, 4500.0),))
    for seed in (0, 1):
        r = simulate(scn, seed=seed)
        m_err, _ = _after_relaunch(r.trace, 4500.0)
        assert m_err.size, seed  # published again
        assert m_err.max() <= 0.04, (seed, m_err.max())
        assert abs(r.metrics["mass_error_final_pct"]) <= 2.0


def test_with_the_default_prior_the_delivery_is_learnt_without_forgetting_and_stops_without_a_change_keep_the_mass():
    """22 → 8 t lies within the relaunch prior (MEST_LoadChangeStd_kg = 10,000 kg): the relaunch's
    innovations are what the noise explains (λ = 1), and one second after moving the raw mass is the
    new one within 10 % (the old one is 175 % off; what is left is the road load under the truck, known
    to about 0.03 m/s² after the braking: bench/estimation_bound.py). After stops without a change the
    published mass stays within 4 %."""
    est = default_calibration().estimator
    assert est.load_change_std_kg == 10000.0
    for seed in (0, 1):
        tr = simulate("delivery-stop", seed=seed).trace
        e = estimate_log(measurements_from_trace(tr))
        assert e["mass_lambda"].min() == 1.0
        t = tr["t_s"]
        moving = np.nonzero((t > RELAUNCH_S - 1.0) & (tr["speed_kmh"] > 0.5))[0][0]
        k = moving + 100
        assert abs(e["mass_raw_kg"][k] - 8000.0) / 8000.0 <= 0.10, (seed, e["mass_raw_kg"][k])
        r = simulate("stop-and-go", seed=seed)
        assert r.metrics["mass_error_published_max_pct"] <= 4.0, (seed, r.metrics)


def test_with_the_delay_known_the_pick_up_is_relearnt_from_the_relaunch_fit():
    """8 → 22 t with the torque delay known (``MEST_TorqueDelayStd_s`` 0), with the driver who answers
    the raw measured speed (``speed_lag_s`` 0): the relaunch's fit is handed over and the new mass is
    within 2 % by 3 s after moving, in every seed. The fit's consistency test compares a refit only with
    earlier fits at least ``LF_CONSIST_RATIO`` times less certain; with 1.3 it refused seed 2's
    constant-road relaunch (a refit at σ 1.70 % that moved 3.6 of √(σ_then² − σ_now²) from one at
    2.35 %), and the mass was re-learnt only at the shift, 7.2 s after moving.

    With the default driver (the speed seen through a 0.3 s lag) the same relaunch's fit ends at
    σ 1.51–1.6 %, just above the hand-over's 1.5 % (its errors over 12 seeds: mean −1.0 %, spread
    1.8 %), and the mass is re-learnt at the first shift, 7.2 s after moving (``docs/LAUNCH_CLASSES.md``)."""
    from backend.sim.driver import DEFAULT_DRIVER
    from backend.tcu.calibration import from_dataset
    from backend.tcu.defaults import paper_default_dataset

    ds = paper_default_dataset()
    ds.parameters["MEST_TorqueDelayStd_s"].values = 0.0
    cal = from_dataset(ds)
    robot = DEFAULT_DRIVER._replace(speed_lag_s=0.0)
    for seed in (0, 1, 2):
        r = simulate("pickup-stop", seed=seed, calibration=cal, driver=robot)
        relearn = r.metrics["mass_relearn_s"][0]
        assert relearn is not None and relearn <= 3.0, (seed, relearn)
