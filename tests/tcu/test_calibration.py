"""The one conversion from a stored dataset into the controller's typed calibration."""

import numpy as np
import pytest

from backend.sim import simulate
from backend.tcu.calibration import default_calibration, from_dataset
from backend.tcu.defaults import paper_default_dataset
from backend.truck.vehicle import PAPER_VEHICLE


def test_paper_default_has_units_groups_limits_and_a_fuzzy_system():
    ds = paper_default_dataset()
    assert ds.fuzzy is not None
    for p in ds.parameters.values():
        assert p.group and p.description, p.name
        assert p.min is not None and p.max is not None, p.name
        vals = np.asarray(p.values, dtype=float)
        assert np.all(vals >= p.min) and np.all(vals <= p.max), p.name
    kinds = {p.kind for p in ds.parameters.values()}
    assert {"scalar", "array", "curve", "map"} <= kinds
    assert ds.parameters["FZY_OffsetMap"].derived


def test_tcu_nominal_vehicle_is_table_1():
    veh = default_calibration().vehicle
    assert veh.mass_unloaded_kg == 6800.0
    np.testing.assert_array_equal(veh.gear_ratios, [55.75, 32.7, 13.68])
    assert veh.wheel_radius_m == PAPER_VEHICLE.wheel_radius_m == 0.512
    assert veh.roll_coeff == 0.0041 and veh.drag_coeff == 0.56 and veh.frontal_area_m2 == 7.92


def test_conversion_reads_every_edit():
    ds = paper_default_dataset()
    ds.parameters["SHFT_MinTimeInGear_s"].values = 3.5
    ds.parameters["SHFT_Up23_kmh"].values = [30.0] * len(ds.parameters["SHFT_Up23_kmh"].x)
    cal = from_dataset(ds)
    assert cal.schedule.min_time_in_gear_s == 3.5
    np.testing.assert_array_equal(cal.schedule.up23_kmh, 30.0)


def test_missing_or_misshapen_parameters_are_named():
    ds = paper_default_dataset()
    del ds.parameters["SHFT_Dn21_kmh"]
    with pytest.raises(KeyError, match="SHFT_Dn21_kmh"):
        from_dataset(ds)
    ds = paper_default_dataset()
    ds.parameters["VEH_GearRatio"].values = [55.75, 32.7]
    with pytest.raises(ValueError, match="VEH_GearRatio"):
        from_dataset(ds)
    ds = paper_default_dataset()
    ds.parameters["SHFT_MinTimeInGear_s"].kind = "array"
    ds.parameters["SHFT_MinTimeInGear_s"].values = [1.0]
    with pytest.raises(ValueError, match="SHFT_MinTimeInGear_s"):
        from_dataset(ds)


def test_a_later_upshift_line_delays_the_first_upshift():
    """Raising the 1→2 line by 4 km/h: the truck upshifts later and faster (physics, not a constant)."""
    base = simulate("hill-10deg", noise=False)
    ds = paper_default_dataset()
    p = ds.parameters["SHFT_Up12_kmh"]
    p.values = [v + 4.0 for v in p.values]
    later = simulate("hill-10deg", noise=False, calibration=ds)
    s0, s1 = base.summary["shifts"][0], later.summary["shifts"][0]
    assert (s0["from_gear"], s0["to_gear"]) == (s1["from_gear"], s1["to_gear"]) == (1, 2)
    assert s1["t_s"] > s0["t_s"]
    assert s1["speed_kmh"] == pytest.approx(s0["speed_kmh"] + 4.0, abs=0.6)
