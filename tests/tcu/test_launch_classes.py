"""Launch classes the launch fit was not tuned on (issue 10, item 7): grades, rolling before the pedal,
creeping, a driver on a downhill. The bounds come from ``bench/estimator_accuracy.py --only "launch
class"`` (3 seeds × 5 masses) and from the hand-over statistics over 20 seeds (the fit's considered
1σ is honest: rms of error/σ 0.6–1.2, so three times MEST_LaunchFitStd bounds a hand-over).
"""

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.scenarios import Scenario

MOVING_KMH = 0.5


def _pedal_launch(m, pedal_t_s, pedal_pct, brake_t_s=(0.0,), brake_pct=(0.0,), grade_sin=0.0):
    return Scenario.custom(
        duration_s=30.0,
        mass_kg=m,
        grade_t_s=(0.0,),
        grade_sin=(grade_sin,),
        pedal_t_s=pedal_t_s,
        pedal_pct=pedal_pct,
        brake_t_s=brake_t_s,
        brake_pct=brake_pct,
    )


def _slow_foot(m, grade_sin):
    """Brake released at 1.0–1.2 s, the pedal only from 1.7 s: on a grade the truck rolls first."""
    return _pedal_launch(
        m, (0.0, 1.7, 3.7, 12.0), (0.0, 0.0, 30.0, 60.0), (0.0, 1.0, 1.2), (30.0, 30.0, 0.0), grade_sin
    )


def _gentle_on_grade(m, grade_sin):
    """Brake off at 1 s as the pedal starts, 0→20 % over 3 s."""
    return _pedal_launch(
        m, (0.0, 1.0, 4.0, 12.0), (0.0, 0.0, 20.0, 60.0), (0.0, 1.0, 1.2), (30.0, 30.0, 0.0), grade_sin
    )


def _published_errors(tr):
    """Largest published mass error (relative) and gradient error (sin α); 0 where nothing is published."""
    mv = tr["mass_est_valid"] > 0
    gv = tr["grade_sin_est_valid"] > 0
    m_err = np.abs(tr["mass_est_kg"][mv] - tr["mass_kg"][mv]) / tr["mass_kg"][mv]
    g_err = np.abs(tr["grade_sin_est"][gv] - tr["grade_sin"][gv])
    assert np.all(np.isfinite(m_err)) and np.all(np.isfinite(g_err))
    return (float(m_err.max()) if m_err.size else 0.0), (float(g_err.max()) if g_err.size else 0.0)


@pytest.mark.parametrize("mass", [6800.0, 14400.0, 22000.0])
def test_a_truck_that_rolls_back_before_the_pedal_is_fitted_from_rest(mass):
    """5 % uphill, brake off 0.5 s before the pedal: the truck rolls back 0.2–0.9 m. Until the window
    restarted only behind standing samples without a trend, it opened while the truck rolled back at
    0.6 km/h (the sensor reads "standstill" up to MEST_MinSpeed_kmh, and a negative speed counted as
    standstill); the fit, started from rest there, had the mass 21 % low at σ 0.4 % (only its residual
    guard refused it) and the filter published 4–9 s after moving. Now the launch fit hands the mass over:
    within 2 % by 0–2.5 s after moving forward (bench, 15 runs), published errors ≤ 1.7 %, and the
    gradient published with it is the road's (0.021 off at 6.8 t before the hand-over used ℓ)."""
    tr = simulate(_slow_foot(mass, 0.05), seed=0).trace
    assert np.min(tr["speed_kmh"]) < -0.5  # it does roll back
    m_err, g_err = _published_errors(tr)
    assert m_err <= 0.03
    assert g_err <= 0.010
    i_fwd = int(np.argmax(tr["speed_kmh"] > MOVING_KMH))
    rel = np.abs(tr["mass_est_kg"] - tr["mass_kg"]) / tr["mass_kg"]
    ok = (tr["mass_est_valid"] > 0) & (rel <= 0.02)
    assert ok.any()
    assert (int(np.argmax(ok)) - i_fwd) * 0.01 <= 3.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_gradient_published_with_a_hand_over_is_the_roads(seed):
    """At the step of a launch-fit hand-over the model gradient came from the filter's raw state
    ``w = ℓ·m/(m + m_rot)`` instead of the road load ℓ: too low by ℓ·m_rot/((m + m_rot)·g), 0.013 on
    3 % and 0.021 on 5 % at 6.8 t (1st gear's rotor ≈ 4,150 kg), for one sample — the published maximum
    of these launches. With ℓ the first published gradient is within 0.006 (bench: 0.001–0.005)."""
    tr = simulate(_gentle_on_grade(6800.0, 0.03), seed=seed).trace
    first = int(np.argmax(tr["grade_sin_est_valid"] > 0))
    assert tr["grade_sin_est_valid"][first] == 1
    assert tr["mass_est_valid"][first] == 1
    assert abs(tr["grade_sin_est"][first] - 0.03) <= 0.006


@pytest.mark.parametrize("grade_sin", [0.03, -0.03])
@pytest.mark.parametrize("mass", [6800.0, 14400.0, 22000.0])
def test_gentle_launch_on_a_grade_publishes_within_the_hand_over_bound(mass, grade_sin):
    """Gentle launches on ±3 %: the launch fit hands over in every run (1–3.4 s after moving) at a
    considered 1σ of 1.3–1.5 %. Its errors are what that σ says (20 seeds: rms(error/σ) 0.6–1.2, mean
    −0.1 to −0.6 %), so they pass 2 % in a quarter of the runs and 3 % now and then (bench: 3.21 % worst);
    3 × MEST_LaunchFitStd = 4.5 % bounds them. The gradient stays within 0.010 (bench: 0.0085)."""
    for seed in range(3):
        tr = simulate(_gentle_on_grade(mass, grade_sin), seed=seed).trace
        m_err, g_err = _published_errors(tr)
        assert tr["mass_est_valid"].any()
        assert m_err <= 0.045, (seed, m_err)
        assert g_err <= 0.010, (seed, g_err)


@pytest.mark.parametrize("mass", [6800.0, 22000.0])
def test_creeping_and_a_downhill_driver_launch_publish_nothing_wrong(mass):
    """A creeping launch (pedal 0→8 % over 10 s) and a speed-following driver's launch on a 5 % downhill
    (brake, little traction) teach neither the launch fit (σ 4–5 % at its 8 s limit; 11–40 % downhill)
    nor the filter within 30 s: nothing is published — and nothing wrong may be."""
    creep = _pedal_launch(mass, (0.0, 1.0, 11.0), (0.0, 0.0, 8.0))
    downhill = Scenario.custom(
        duration_s=30.0,
        mass_kg=mass,
        grade_t_s=(0.0,),
        grade_sin=(-0.05,),
        target_t_s=(0.0, 2.0, 14.0),
        target_speed_kmh=(0.0, 0.0, 30.0),
    )
    for scn in (creep, downhill):
        tr = simulate(scn, seed=1).trace
        assert np.max(tr["speed_kmh"]) > 5.0  # it did drive
        m_err, g_err = _published_errors(tr)
        assert m_err <= 0.03
        assert g_err <= 0.015
        # no gradient without a mass (the gradient depends on it)
        assert not np.any((tr["grade_sin_est_valid"] > 0) & (tr["mass_est_valid"] == 0))
