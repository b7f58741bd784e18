"""The published mass carries its uncertainty: ``mass_est_std_kg`` (1σ) is NaN exactly while the mass is not
known, at most ``MEST_OutputStd`` of the mass when it is published, and the published errors are what it says
(within 3σ on every launch class, gentle pedal, full pedal and speed-following driver)."""

import numpy as np
import pytest

from backend.sim import simulate
from backend.tcu.calibration import default_calibration

OUTPUT_STD = default_calibration().estimator.output_std


@pytest.mark.parametrize(
    "scenario, mass_kg",
    [
        ("estimator-hill", 14400.0),
        ("hill-10deg", 22000.0),
        ("stop-and-go", 14400.0),
        ("stop-and-go", 22000.0),
        ("hill-40kmh", 14400.0),
        ("hill-40kmh", 22000.0),
    ],
)
def test_the_published_mass_says_how_well_it_is_known(scenario, mass_kg):
    for seed in range(3):
        tr = simulate(scenario, mass_kg=mass_kg, seed=seed).trace
        est, std = tr["mass_est_kg"], tr["mass_est_std_kg"]
        assert np.array_equal(np.isnan(est), np.isnan(std))
        known = np.nonzero(~np.isnan(est))[0]
        assert known.size, (scenario, seed)
        k = known[0]
        assert 0.0 < std[k] <= OUTPUT_STD * est[k] * 1.0001
        err = abs(est[k] - tr["mass_kg"][k])
        assert err <= 3.0 * std[k], (scenario, seed, err, std[k])
        # the uncertainty does not grow without reason once known (no excitation: it stays)
        assert np.nanmax(std[known] / est[known]) <= OUTPUT_STD * 1.0001


@pytest.mark.parametrize("scenario, mass_kg", [("stop-and-go", 22000.0), ("hill-40kmh", 14400.0)])
def test_the_stated_uncertainty_is_the_scatter_of_the_published_masses(scenario, mass_kg):
    """24 seeds: the errors at publication, in units of the σ published with them, scatter with a standard
    deviation near 1 (measured 0.90–0.92) and none beyond 3 — the σ is neither hopeful nor padded."""
    z = []
    for seed in range(24):
        tr = simulate(scenario, mass_kg=mass_kg, seed=seed).trace
        k = int(np.argmax(tr["mass_est_valid"] > 0))
        z.append((tr["mass_est_kg"][k] - mass_kg) / tr["mass_est_std_kg"][k])
    z = np.asarray(z)
    assert 0.6 < float(np.std(z)) < 1.35, z
    assert float(np.max(np.abs(z))) < 3.0, z
    assert abs(float(np.mean(z))) < 0.6, z
