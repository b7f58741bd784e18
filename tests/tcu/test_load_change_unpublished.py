"""A load change after a drive that never published its mass (issue 10, item 4).

A short shunting move (0→8 km/h→0 within 6–10 s) teaches the filter part of the mass without
publishing it. If the truck is then loaded or unloaded in a long stop, what the filter learnt is of
the old load. Before the fix the re-confirmation after a stop was armed only for a published or held
mass, so the relaunch took the new load's acceleration for a road (a downhill for an unloaded truck)
and published a mass 32–39 % off (22 → 8 t), 3.1–3.8 % off (8 → 22 t). Now every stop of
``MEST_Relearn_s`` after the truck has moved re-opens the mass.
"""

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.scenarios import Scenario


def _shunt_then_load_change(m0_kg, m1_kg, leg_s):
    return Scenario.custom(
        duration_s=70.0,
        mass_kg=m0_kg,
        grade_t_s=(0.0,),
        grade_sin=(0.0,),
        target_t_s=(0.0, 2.0, 2.0 + leg_s / 2, 2.0 + leg_s, 40.0, 52.0, 70.0),
        target_speed_kmh=(0.0, 0.0, 8.0, 0.0, 0.0, 30.0, 30.0),
        load_changes=((20.0, m1_kg),),
        id="shunt-load-change",
    )


@pytest.mark.parametrize("m0_kg, m1_kg", [(22_000.0, 8_000.0), (8_000.0, 22_000.0)])
@pytest.mark.parametrize("leg_s", [6.0, 10.0])
@pytest.mark.parametrize("launch_fit", [True, False])
def test_mass_learnt_but_not_published_is_reopened_by_a_load_change(m0_kg, m1_kg, leg_s, launch_fit):
    from backend.tcu.defaults import paper_default_dataset

    ds = paper_default_dataset()
    if not launch_fit:
        ds.parameters["MEST_LaunchFitStd"].values = 0.0  # the filter alone publishes
    for seed in range(2):
        tr = simulate(_shunt_then_load_change(m0_kg, m1_kg, leg_s), seed=seed, calibration=ds).trace
        t = tr["t_s"]
        valid = tr["mass_est_valid"] > 0
        assert not (valid & (t < 20.0)).any(), "the shunting move is not meant to publish"
        assert valid.any(), "the relaunch publishes the new mass"
        err = np.abs(tr["mass_est_kg"][valid] / tr["mass_kg"][valid] - 1.0)
        std = tr["mass_est_std_kg"][valid] / tr["mass_kg"][valid]
        assert err.max() < 0.03, f"seed {seed}: published mass {err.max():.1%} off"
        assert np.all(err <= 3.0 * std + 0.005), "the stated σ covers the error"
        g = tr["grade_sin_est_valid"] > 0
        assert np.max(np.abs(tr["grade_sin_est"][g] - tr["grade_sin"][g])) < 0.015, "no load change taken for a hill"
