"""Shared helpers of the TCU tests."""

import numpy as np

from backend.sim.scenarios import Scenario
from backend.tcu.defaults import paper_default_dataset
from calib_store.model import Dataset


def calibration(**values) -> Dataset:
    """``paper-default`` with the named scalar parameters changed (``MEST_ShiftCheckZ=0.0`` …)."""
    ds = paper_default_dataset()
    for name, v in values.items():
        ds.parameters[name].values = v
    return ds


def published_z(tr) -> np.ndarray:
    """|published mass error| / stated 1σ per sample of a trace (NaN while not published)."""
    v = tr["mass_est_valid"] > 0
    return np.where(v, np.abs(tr["mass_est_kg"] - tr["mass_kg"]) / tr["mass_est_std_kg"], np.nan)


def driver_launch_on_road(m_kg, x_m, grade_sin, scenario_id="driver-launch-on-road"):
    """A speed-following driver, 0→30 km/h from 2 s to 14 s, 30 s long, on a road over distance
    (breakpoints ``x_m`` in m, ``grade_sin`` in sin α)."""
    scn = Scenario.custom(
        duration_s=30.0,
        mass_kg=m_kg,
        grade_t_s=(0.0,),
        grade_sin=(0.0,),
        target_t_s=(0.0, 2.0, 14.0),
        target_speed_kmh=(0.0, 0.0, 30.0),
        id=scenario_id,
    )
    return scn.with_grade_over_distance(tuple(x_m), tuple(grade_sin))


def foot_of_ramp(m_kg, x0_m):
    """:func:`driver_launch_on_road` on a road flat to ``x0_m``, then 0→6 % over 10 m."""
    return driver_launch_on_road(m_kg, (0.0, x0_m, x0_m + 10.0), (0.0, 0.0, 0.06), "foot-of-ramp")
