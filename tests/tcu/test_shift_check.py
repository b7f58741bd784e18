"""Each shift tests the published mass (``MEST_ShiftCheckZ``), and a mass beyond the calibrated range
is not published (issue 10, items 3 and 7: a number shown as known must be true).

The drive that needs them: a pedal launch while the scenario's gradient rises over time from the
start (0 → 10 % over 10 s, or 0 → −6 %). A force ramp and a road-load ramp that are both linear in
time cannot be told apart, so the launch fit (which holds the road constant over the first metres,
as a road is) hands over a mass 20–88 % off with a 1σ of 1.4 %. Until a shift nothing can tell; the
shift's torque interruption can (``bench/estimator_accuracy.py --only "gradient rises over time"``).
On 130 ordinary drives (paper scenarios, stop-and-go, load changes, noise ×2, 30 ms delay; 10 seeds)
the 613 checks had z rms 0.66 and max 2.2, and refuted nothing.
"""

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.scenarios import Scenario
from backend.tcu.calibration import from_dataset
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.measurement import measurements_from_trace
from tests.tcu.helpers import calibration as _calibration
from tests.tcu.helpers import published_z as _z


def _pedal_launch_on_rising_grade(m_kg, grade_end_sin, t_start_s=0.01):
    return Scenario.custom(
        duration_s=40.0,
        mass_kg=m_kg,
        grade_t_s=(0.0, t_start_s, t_start_s + 10.0),
        grade_sin=(0.0, 0.0, grade_end_sin),
        pedal_t_s=(0.0, 1.0, 6.0, 15.0),
        pedal_pct=(0.0, 0.0, 30.0, 80.0),
        id="pedal-on-rising-grade",
    )


@pytest.mark.parametrize("m_kg, grade_end_sin", [(15_000.0, 0.10), (15_000.0, -0.06), (22_000.0, -0.06)])
def test_a_shift_refutes_a_mass_the_launch_got_wrong(m_kg, grade_end_sin):
    scn = _pedal_launch_on_rising_grade(m_kg, grade_end_sin)
    ds = _calibration()
    tr = simulate(scn, seed=0, calibration=ds).trace
    t = tr["t_s"]
    z = _z(tr)
    first_shift_s = t[np.nonzero(np.diff(tr["gear"]) != 0)[0][0]]
    # the launch's hand-over was wrong far beyond its σ (what the check is for) ...
    assert np.nanmax(z[t < first_shift_s]) > 10.0
    # ... the shift refuted it: not known for a while, then re-learnt, and true to its σ at the end
    valid = tr["mass_est_valid"] > 0
    after = t > first_shift_s
    assert (~valid & after).any(), "the refuted mass is marked not known"
    end = t > 30.0
    assert valid[end].all()
    assert np.nanmax(z[end]) < 3.0
    assert np.max(np.abs(tr["mass_est_kg"][end] / tr["mass_kg"][end] - 1.0)) < 0.05
    log = estimate_log(measurements_from_trace(tr), cal=from_dataset(ds).estimator, veh=from_dataset(ds).vehicle)
    assert log["mass_refuted"][-1] >= 1
    # without the checks (this one and the road test) the wrong mass stays published to the end
    tr0 = simulate(scn, seed=0, calibration=_calibration(MEST_ShiftCheckZ=0.0, MEST_RoadCheckLlr=0.0)).trace
    assert np.nanmax(_z(tr0)[end]) > 5.0


@pytest.mark.parametrize(
    "scenario, mass_kg, kw",
    [
        ("stop-and-go", 14_400.0, {}),
        ("estimator-hill", 6_800.0, {}),
        ("estimator-flat", 22_000.0, {}),
        ("hill-10deg", 22_000.0, {"strategy": "adaptive"}),
        ("delivery-stop", None, {}),
    ],
)
def test_ordinary_drives_are_not_refuted(scenario, mass_kg, kw):
    """The test's z on drives the filter models right: no refutation, and the checks ran."""
    ds = _calibration()
    cal = from_dataset(ds)
    n_checks = 0
    for seed in range(3):
        tr = simulate(scenario, mass_kg=mass_kg, seed=seed, calibration=ds, **kw).trace
        log = estimate_log(measurements_from_trace(tr), cal=cal.estimator, veh=cal.vehicle)
        assert log["mass_refuted"][-1] == 0
        z = log["shift_check_z"][np.isfinite(log["shift_check_z"])]
        n_checks += z.size
        assert np.all(z < cal.estimator.shift_check_z)
    assert n_checks >= 3


def test_a_mass_beyond_the_calibrated_range_is_not_published():
    """A road rising over time under a 22 t truck launching gently misleads the filter to a mass above
    MEST_MassMax_kg (30 t). Before, it was published clipped to 30 t with a 1σ of 2.3 % (36 % off)."""
    ds = _calibration()
    cal = from_dataset(ds).estimator
    tr = simulate(_pedal_launch_on_rising_grade(22_000.0, 0.10, t_start_s=2.0), seed=0, calibration=ds).trace
    valid = tr["mass_est_valid"] > 0
    assert not np.any(tr["mass_est_kg"][valid] >= cal.mass_max_kg - 1.0), "no clipped mass published as known"
    z = _z(tr)
    assert not np.any(z[valid] > 3.0)
