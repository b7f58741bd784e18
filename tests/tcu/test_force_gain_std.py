"""The force model's accuracy in the published mass σ (``MEST_ForceGainStd``, issue 10, items 3 and 7).

A gain error of the traction force model (network torque × ``VEH_DrivelineEff``) scales the mass the
filter learns from changes of force, and no drive can teach it: with the plant's driveline efficiency two
points below the TCU's nominal 0.90 (and its rolling resistance 20 % above), the paper's estimator cases
publish masses 2–4.5 % off with a stated 1σ of about 0.7–1.4 % (z up to 6.4). The calibrated accuracy is
added to the published σ in quadrature; when and what is published does not change.
"""

import numpy as np
import pytest

from backend.sim import simulate
from backend.tcu.calibration import from_dataset
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.measurement import measurements_from_trace
from backend.truck.vehicle import PAPER_VEHICLE
from tests.tcu.helpers import calibration as _calibration

MISMATCH = PAPER_VEHICLE._replace(
    roll_coeff=PAPER_VEHICLE.roll_coeff * 1.2, driveline_eff=PAPER_VEHICLE.driveline_eff - 0.02
)
CASES = [("estimator-hill", 6_800.0), ("estimator-hill", 14_400.0), ("estimator-flat", 22_000.0)]


def _end_z(tr):
    end = tr["t_s"] > tr["t_s"][-1] - 10.0
    valid = (tr["mass_est_valid"] > 0) & end
    return np.max(np.abs(tr["mass_est_kg"][valid] - tr["mass_kg"][valid]) / tr["mass_est_std_kg"][valid])


def test_a_force_model_error_is_covered_by_the_calibrated_accuracy():
    exact, stated = _calibration(), _calibration(MEST_ForceGainStd=0.025)
    z_exact, z_stated = [], []
    for scenario, m in CASES:
        a = simulate(scenario, mass_kg=m, seed=0, calibration=exact, vehicle=MISMATCH).trace
        b = simulate(scenario, mass_kg=m, seed=0, calibration=stated, vehicle=MISMATCH).trace
        # the same masses, published at the same times; only the σ differs
        np.testing.assert_array_equal(a["mass_est_kg"], b["mass_est_kg"])
        np.testing.assert_array_equal(a["mass_est_valid"], b["mass_est_valid"])
        v = a["mass_est_valid"] > 0
        rel_a, rel_b = a["mass_est_std_kg"][v] / a["mass_est_kg"][v], b["mass_est_std_kg"][v] / b["mass_est_kg"][v]
        np.testing.assert_allclose(rel_b, np.sqrt(rel_a**2 + 0.025**2), rtol=1e-9)
        z_exact.append(_end_z(a))
        z_stated.append(_end_z(b))
    assert max(z_exact) > 3.0, "the mismatch is beyond the filter's own σ (else the case proves nothing)"
    assert max(z_stated) < 3.0


@pytest.mark.parametrize("gain", [0.0, 0.02])
def test_the_published_sigma_is_the_filters_with_the_gain_in_quadrature(gain):
    ds = _calibration(MEST_ForceGainStd=gain)
    cal = from_dataset(ds)
    tr = simulate("hill-10deg", mass_kg=22_000.0, seed=0, calibration=ds, strategy="adaptive").trace
    log = estimate_log(measurements_from_trace(tr), cal=cal.estimator, veh=cal.vehicle)
    v = tr["mass_est_valid"] > 0
    assert v.any()
    # (and the mass's lag behind the fast road mode's, test_fast_road_modes.py)
    expected = np.sqrt(log["mass_rel_std"][v] ** 2 + gain**2 + log["mass_lag_rel"][v] ** 2)
    np.testing.assert_allclose(log["mass_published_rel_std"][v], expected, rtol=1e-12)
    np.testing.assert_allclose(tr["mass_est_std_kg"][v] / tr["mass_est_kg"][v], expected, rtol=1e-9)
