"""Each launch tests a published mass (``model_checks.launch_check``), and the launch fit fits every launch
from standstill, not only the first (issue 10, items 4 and 7).

The drive: a load change in a stop shorter than ``MEST_Relearn_s`` (5 s), which the filter assumes does
not happen, so the old mass stays published. Before this session the launch fit's window never opened
again after the first launch (the test for a standing truck read the first window's last, moving,
samples), the shift test's copy carried the old load's mass through the stop, and the wrong mass stayed
published for 13–47 s after the relaunch (to the end of the run for 22 → 8 t). Now the relaunch's fit
refutes it within 0.7–3.1 s of moving, and the shift test restarts at every stop.
"""

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.scenarios import Scenario
from backend.tcu.calibration import default_calibration
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.measurement import measurements_from_trace
from backend.truck.vehicle import G_MPS2


def _short_stop(m0_kg, m1_kg, stop_s=2.0):
    return Scenario.custom(
        duration_s=75.0,
        mass_kg=m0_kg,
        grade_t_s=(0.0,),
        grade_sin=(0.0,),
        target_t_s=(0.0, 2.0, 14.0, 20.0, 27.0, 27.0 + stop_s, 41.0 + stop_s, 75.0),
        target_speed_kmh=(0.0, 0.0, 30.0, 30.0, 0.0, 0.0, 40.0, 40.0),
        load_changes=((27.0 + stop_s / 2, m1_kg),),
        id="short-stop-load-change",
    )


def test_the_launch_fit_fits_every_launch_from_standstill():
    dc = default_calibration()
    tr = simulate("stop-and-go", mass_kg=22_000.0, seed=0).trace
    log = estimate_log(measurements_from_trace(tr), cal=dc.estimator, veh=dc.vehicle)
    t = tr["t_s"]
    restarts = t[1:][np.diff(log["launch_fit_samples"]) < 0]
    stops = t[1:][(tr["speed_kmh"][1:] < 0.1) & (tr["speed_kmh"][:-1] >= 0.1)]
    assert stops.size >= 2
    for stop in stops:
        assert ((restarts > stop) & (restarts < stop + 10.0)).any(), f"no launch window after the stop at {stop:.1f} s"


@pytest.mark.parametrize("m0_kg, m1_kg", [(22_000.0, 8_000.0), (8_000.0, 22_000.0)])
def test_a_load_change_in_a_short_stop_is_refuted_by_the_relaunch(m0_kg, m1_kg):
    dc = default_calibration()
    for seed in range(2):
        tr = simulate(_short_stop(m0_kg, m1_kg), seed=seed).trace
        t = tr["t_s"]
        valid = tr["mass_est_valid"] > 0
        z = np.where(valid, np.abs(tr["mass_est_kg"] - tr["mass_kg"]) / tr["mass_est_std_kg"], 0.0)
        changed = int(np.argmax(tr["mass_kg"] != m0_kg))
        relaunch = changed + int(np.argmax(tr["speed_kmh"][changed:] > 0.5))
        wrong_s = np.sum(z[relaunch:] > 3.0) * 0.01
        assert wrong_s <= 4.0, f"seed {seed}: the old mass stayed published {wrong_s:.1f} s after the relaunch"
        assert valid[t > 60.0].all(), "the new mass is published again"
        assert np.max(z[t > 60.0]) < 3.0
        log = estimate_log(measurements_from_trace(tr), cal=dc.estimator, veh=dc.vehicle)
        assert log["mass_refuted"][-1] >= 1


def test_after_a_launch_refutes_the_mass_the_filter_relearns_on_the_fits_road():
    """22 → 8 t in a 2 s stop, seed 3. Between the relaunch and the refutation (about 1 s) the filter,
    holding 22 t, took the light truck's acceleration for a downhill (−0.6 m/s² of road load on the
    flat). When the mass was re-opened on that road, it was learnt from it: published 10 % off with
    z 3.9 to the end of the run. The filter now takes the fit's mass and road with their covariance
    (not known until confirmed): over 24 such drives (22 → 8, 18 → 7, 14.4 → 6.8, 8 → 22 t; seeds
    0–5) none is beyond 3σ after 45 s."""
    dc = default_calibration()
    tr = simulate(_short_stop(22_000.0, 8_000.0), seed=3).trace
    log = estimate_log(measurements_from_trace(tr), cal=dc.estimator, veh=dc.vehicle)
    assert log["mass_refuted"][-1] >= 1
    t = tr["t_s"]
    refuted = int(np.argmax(log["mass_refuted"] >= 1))
    # right after the refutation the road load is the fit's: near the flat road's rolling resistance
    # (g·f = 0.040 m/s²), not the downhill the filter had taken up
    flat_load = G_MPS2 * dc.vehicle.roll_coeff
    assert abs(log["load_mps2"][refuted + 1] - flat_load) < 0.15, log["load_mps2"][refuted + 1]
    valid = tr["mass_est_valid"] > 0
    z = np.where(valid, np.abs(tr["mass_est_kg"] - tr["mass_kg"]) / tr["mass_est_std_kg"], 0.0)
    assert valid[t > 60.0].all()
    assert np.max(z[t > 45.0]) < 3.0, np.max(z[t > 45.0])
