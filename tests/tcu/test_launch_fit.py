"""The launch fit (backend/tcu/launch_fit.py): mass and road load from a launch from standstill.

Physics: with ideal sensors it recovers the mass and the gradient of launches on level, rising and falling
roads at any mass. Statistics: with the sensors' noise its errors scatter as its stated uncertainty says,
and that uncertainty is the Cramér–Rao bound of bench/estimation_bound.py (the fit is efficient). Use: it
makes a gentle launch's mass known before the 10° hill begins, where the filter alone learnt it only at the
first shift; a hill that begins inside the window is not taken for mass.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.scenarios import Scenario
from backend.tcu.calibration import default_calibration, from_dataset
from backend.tcu.defaults import paper_default_dataset
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.measurement import measurement_log, measurements_from_trace

_SPEC = importlib.util.spec_from_file_location(
    "estimation_bound", Path(__file__).resolve().parents[2] / "bench" / "estimation_bound.py"
)
bound = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bound)

DT = 0.01
CAL = default_calibration()
# fit on, never handed over: the fit's own estimate at every refit, for the checks
WATCH = CAL.estimator._replace(launch_fit_std=1e-9)


def _gentle(mass_kg, grade_sin, pedal_end_pct=20.0, duration_s=10.0):
    return Scenario.custom(
        duration_s=duration_s,
        mass_kg=mass_kg,
        grade_t_s=(0.0,),
        grade_sin=(grade_sin,),
        pedal_t_s=(0.0, 0.5, 5.5),
        pedal_pct=(0.0, 0.0, pedal_end_pct),
        id="gentle-launch",
    )


def _head(log, n):
    return measurement_log(*(np.asarray(a)[:n] for a in log))


def _fit_at(tr, t_after_moving_s, cal=WATCH):
    """The launch fit's (mass, σ_rel, sin α) at ``t_after_moving_s`` after the truck starts to move."""
    mv = int(np.argmax(tr["speed_kmh"] > 0.0))
    k = mv + int(round(t_after_moving_s / DT))
    sig = estimate_log(_head(measurements_from_trace(tr), k + 1), cal=cal, veh=CAL.vehicle)
    return sig["launch_fit_mass_kg"][k], sig["launch_fit_rel_std"][k], sig["launch_fit_sin"][k]


@pytest.mark.parametrize(
    "mass_kg, grade_sin, pedal",
    [(6800.0, 0.0, 20.0), (14400.0, 0.03, 35.0), (22000.0, 0.05, 45.0), (10000.0, -0.02, 15.0), (22000.0, 0.0, 20.0)],
)
def test_ideal_sensors_give_the_mass_and_the_gradient_of_any_launch(mass_kg, grade_sin, pedal):
    tr = simulate(_gentle(mass_kg, grade_sin, pedal), noise=False).trace
    m, rel, s = _fit_at(tr, 3.0)
    assert m == pytest.approx(mass_kg, rel=0.004)
    assert s == pytest.approx(grade_sin, abs=0.0008)
    assert 0.0 < rel < 0.2  # what the noise model would leave (the sensors here are ideal)


def test_errors_scatter_as_the_stated_uncertainty_and_that_is_the_cramer_rao_bound():
    """24 seeds of hill-10deg at 14.4 t, 4.5 s after moving (before the hill): the spread of the fit's mass
    matches the σ it states, which matches the bound — no estimator can do better, and this one does not do
    worse."""
    errs, stated, crb = [], [], []
    for seed in range(24):
        tr = simulate("hill-10deg", mass_kg=14400.0, seed=seed).trace
        m, rel, _ = _fit_at(tr, 4.5)
        errs.append(m / 14400.0 - 1.0)
        stated.append(rel)
        if seed < 3:
            i0 = bound.standstill_start(tr)
            i1 = int(np.argmax(tr["speed_kmh"] > 0.0)) + 450
            crb.append(bound.launch_bound(tr, i0, i1, delay_std_s=CAL.estimator.torque_delay_std_s))
    spread = float(np.std(errs))
    assert abs(float(np.mean(errs))) < 0.5 * spread  # noise, not bias (measured: −0.3 % ± 0.14 % on 90 seeds)
    assert 0.65 < spread / float(np.mean(stated)) < 1.5, (spread, np.mean(stated))
    assert float(np.mean(stated)) == pytest.approx(float(np.mean(crb)), rel=0.25)


@pytest.mark.parametrize("mass_kg", [6800.0, 14400.0, 22000.0])
def test_the_hill_10deg_mass_is_known_before_the_hill_where_the_filter_alone_waited_for_the_shift(mass_kg):
    errs, t_pub = [], []
    for seed in range(3):
        tr = simulate("hill-10deg", mass_kg=mass_kg, seed=seed, strategy="adaptive").trace
        k = int(np.argmax(tr["mass_est_valid"] > 0))
        t_pub.append(tr["t_s"][k])
        errs.append(abs(tr["mass_est_kg"][k] / mass_kg - 1.0))
        # nothing before it: the mass and the gradient are unknown, not wrong
        assert np.all(np.isnan(tr["mass_est_kg"][:k]))
    assert max(t_pub) < 5.5, t_pub  # the hill begins at 5 s and rises 0.0116 sin α per second
    # the bound before the hill is 1.2–1.3 % (bench/estimation_bound.py): 2 % is 1.6σ, 3 % about 2.4σ
    assert max(errs) < 0.03, errs
    assert float(np.median(errs)) < 0.02, errs
    # the filter alone (launch fit off): the gentle pedal teaches it nothing before the first shift
    ds = paper_default_dataset()
    ds.parameters["MEST_LaunchFitStd"].values = 0.0
    tr = simulate("hill-10deg", mass_kg=mass_kg, seed=0, strategy="adaptive", calibration=ds).trace
    assert tr["t_s"][int(np.argmax(tr["mass_est_valid"] > 0))] > 5.5


def test_a_hill_that_begins_inside_the_window_is_not_taken_for_mass():
    """The grade rises from 0 to 6 % from 2 s after the pedal, while the truck has moved less than a metre: a
    constant-road fit over that window takes the rising road for a heavier truck (8 t was fitted as 9.7 t).
    The consistency of the refits shows it, and the fit is not handed over; on the same launch without the
    hill it is, and right."""
    for mass_kg in (8000.0, 20000.0):
        for hill in (False, True):
            scn = Scenario.custom(
                duration_s=12.0,
                mass_kg=mass_kg,
                grade_t_s=(0.0, 2.5, 7.5),
                grade_sin=(0.0, 0.0, 0.06 if hill else 0.0),
                pedal_t_s=(0.0, 0.5, 5.5, 8.0),
                pedal_pct=(0.0, 0.0, 25.0, 60.0),
                id="hill-in-window",
            )
            for seed in range(2):
                tr = simulate(scn, seed=seed).trace
                sig = estimate_log(measurements_from_trace(tr), cal=CAL.estimator, veh=CAL.vehicle)
                handed = np.nonzero(sig["launch_fit_ready"] > 0)[0]
                if hill:
                    assert handed.size == 0, (mass_kg, seed, sig["launch_fit_mass_kg"][handed[0]])
                else:
                    assert handed.size > 0, (mass_kg, seed)
                    # handed over at 1σ ≤ 1.5 %: within 2.7σ
                    assert abs(sig["launch_fit_mass_kg"][handed[0]] / mass_kg - 1.0) < 0.04, (mass_kg, seed)


def test_switched_off_no_hand_over():
    ds = paper_default_dataset()
    ds.parameters["MEST_LaunchFitStd"].values = 0.0
    cal = from_dataset(ds)
    tr = simulate("hill-10deg", mass_kg=14400.0, seed=0).trace
    sig = estimate_log(measurements_from_trace(tr), cal=cal.estimator, veh=cal.vehicle)
    assert np.all(sig["launch_fit_ready"] == 0) and np.all(np.isnan(sig["launch_fit_mass_kg"]))
    sig_on = estimate_log(measurements_from_trace(tr), cal=CAL.estimator, veh=CAL.vehicle)
    assert np.any(sig_on["launch_fit_ready"] > 0)


def test_a_road_allowed_to_drift_in_time_keeps_a_gentle_launch_from_being_handed_over():
    """MEST_LaunchFitGradeRate_ps counts a gradient drifting in time in the fit's uncertainty. A force ramp
    cannot be told from such a drift, so even 0.001 sin α/s keeps a gentle launch's fit above its threshold:
    the engineer's choice between an early mass (road constant over the launch, the default) and safety on
    scenarios whose gradient rises in time under a crawling truck."""
    ds = paper_default_dataset()
    ds.parameters["MEST_LaunchFitGradeRate_ps"].values = 0.001
    drift = from_dataset(ds).estimator
    tr = simulate("hill-10deg", mass_kg=14400.0, seed=0).trace
    log = measurements_from_trace(tr)
    assert np.any(estimate_log(log, cal=CAL.estimator, veh=CAL.vehicle)["launch_fit_ready"] > 0)
    sig = estimate_log(log, cal=drift, veh=CAL.vehicle)
    assert np.all(sig["launch_fit_ready"] == 0)
    mv = int(np.argmax(tr["speed_kmh"] > 0.0))
    assert sig["launch_fit_rel_std"][mv + 450] > 2.0 * CAL.estimator.launch_fit_std


def test_the_bound_with_an_accelerometer_is_the_bound_without_one_when_it_tells_nothing():
    """bench/estimation_bound.py's accelerometer (a signal the TCU does not have, for what would lift the
    bound): useless (σ huge) it leaves the bound as it is; its bias unknown it adds little (a bias is a
    gradient offset); with a bias known better the bound falls, and never below what the accelerometer
    alone could give."""
    tr = simulate("stop-and-go", mass_kg=14400.0, seed=0).trace
    i0 = bound.standstill_start(tr)
    i1 = bound.first_moving(tr, kmh=0.0) + 400
    plain = bound.launch_bound(tr, i0, i1)
    useless = bound.launch_bound(tr, i0, i1, accel_std_mps2=1e3, accel_bias_std_mps2=1e3)
    assert useless == pytest.approx(plain, rel=1e-3)
    by_bias = [bound.launch_bound(tr, i0, i1, accel_std_mps2=0.05, accel_bias_std_mps2=b) for b in (1.0, 0.02, 0.005)]
    assert plain > by_bias[0] > by_bias[1] > by_bias[2] > 0.0
    assert by_bias[0] > 0.7 * plain  # an unknown bias: the road and the bias are one offset
    assert by_bias[2] < 0.5 * plain
