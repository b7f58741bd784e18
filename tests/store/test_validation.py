"""Every plausibility rule rejects its bad case naming the parameter and the cell; the store is unchanged."""

from __future__ import annotations

import math

import pytest
from store_fixtures import peak_offset_map

from calib_store.store import ValidationFailed, create_version, get_calibration, list_versions, validate_dataset


def _reject(store, changes=None, fuzzy=None, definitions=False):
    """Attempt the write, return the problems, assert nothing was written."""
    before = list_versions(store, "cal")
    head = get_calibration(store, "cal")
    with pytest.raises(ValidationFailed) as exc:
        create_version(
            store,
            "cal",
            base_version=1,
            author="bob",
            message="bad",
            changes=changes,
            fuzzy=fuzzy,
            derive=peak_offset_map,
            definitions=definitions,
        )
    assert list_versions(store, "cal") == before
    assert get_calibration(store, "cal").head_version == head.head_version == 1
    return exc.value.problems


def _has(problems, parameter, cell, axis=None, text=""):
    hits = [p for p in problems if p.parameter == parameter and p.cell == cell and p.axis == axis and text in p.message]
    assert hits, f"no problem {parameter} {cell} {axis} {text!r} in {[p.model_dump() for p in problems]}"


def test_small_dataset_is_plausible(dataset):
    assert validate_dataset(dataset) == []


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_value_rejected_with_cell(store, bad):
    problems = _reject(
        store,
        {
            "EST_GradeComp_sin": {
                "values": [[-0.1, -0.08, -0.06], [0.0, bad, 0.0], [0.1, 0.08, 0.06], [0.2, 0.16, 0.12]]
            }
        },
    )
    _has(problems, "EST_GradeComp_sin", [1, 1], None, "not finite")


def test_non_finite_axis_rejected(store):
    problems = _reject(store, {"SHFT_Up23_kmh": {"x": [0.0, 20.0, math.nan, 60.0, 80.0, 100.0]}})
    _has(problems, "SHFT_Up23_kmh", [2], "x", "not finite")


def test_axis_not_strictly_increasing(store):
    problems = _reject(
        store,
        {
            "EST_GradeComp_sin": {"y": [-1.0, 0.0, 0.0, 2.0]},
            "SHFT_Up23_kmh": {"x": [0.0, 20.0, 40.0, 30.0, 80.0, 100.0]},
        },
    )
    _has(problems, "EST_GradeComp_sin", [2], "y", "strictly increasing")
    _has(problems, "SHFT_Up23_kmh", [3], "x", "strictly increasing")


def test_all_problems_listed_at_once(store):
    problems = _reject(store, {"VEH_Mass0_kg": {"values": 50000.0}, "AMT_ShiftTime_s": {"values": [0.4, -1.0, 9.0]}})
    _has(problems, "VEH_Mass0_kg", None, None, "above the hard limit max 40000.0")
    _has(problems, "AMT_ShiftTime_s", [1], None, "below the hard limit min 0.0")
    _has(problems, "AMT_ShiftTime_s", [2], None, "above the hard limit max 5.0")


def test_map_shape_inconsistent_with_axes(store):
    problems = _reject(
        store,
        {"EST_GradeComp_sin": {"values": [[-0.1, -0.08, -0.06], [0.0, 0.0], [0.1, 0.08, 0.06], [0.2, 0.16, 0.12]]}},
    )
    _has(problems, "EST_GradeComp_sin", [1, 2], None, "row 1 has 2 values for 3 x breakpoints")
    problems = _reject(store, {"EST_GradeComp_sin": {"y": [-1.0, 0.0, 1.0]}})
    _has(problems, "EST_GradeComp_sin", [3, 0], None, "one row per y breakpoint")


def test_curve_shape_inconsistent_with_axis(store):
    problems = _reject(store, {"SHFT_Up23_kmh": {"values": [30.0, 35.0, 41.0, 48.0, 55.0]}})
    _has(problems, "SHFT_Up23_kmh", [5], None, "one value per x breakpoint")


def test_scalar_must_be_a_number(store):
    problems = _reject(store, {"VEH_Mass0_kg": {"values": [1.0, 2.0]}})
    _has(problems, "VEH_Mass0_kg", None, None, "single number")


def test_inverted_limits(store):
    # limits are the parameter's definition (a value edit refuses them; see test_store_hardening.py)
    problems = _reject(store, {"VEH_Mass0_kg": {"min": 9000.0, "max": 8000.0}}, definitions=True)
    _has(problems, "VEH_Mass0_kg", None, None, "limits inverted")


def test_unknown_field_is_a_problem(store):
    problems = _reject(store, {"VEH_Mass0_kg": {"valeus": 1.0}})
    _has(problems, "VEH_Mass0_kg", None, None, "valeus")


@pytest.mark.parametrize(
    ("param", "values", "bad", "cell", "other"),
    [
        # 2->1 at 40 % pedal above 1->2
        ("SHFT_Dn21_kmh", [6.0, 8.0, 25.0, 15.0, 18.0, 21.0], "SHFT_Dn21_kmh", [2], "SHFT_Up12_kmh"),
        # 3->2 equal to 2->3 at 100 % (not strictly below)
        ("SHFT_Dn32_kmh", [20.0, 24.0, 29.0, 35.0, 41.0, 60.0], "SHFT_Dn32_kmh", [5], "SHFT_Up23_kmh"),
        # 1->2 above 2->3 at 0 %
        ("SHFT_Up12_kmh", [33.0, 15.0, 19.0, 24.0, 28.0, 31.0], "SHFT_Up12_kmh", [0], "SHFT_Up23_kmh"),
    ],
)
def test_shift_schedule_order(store, param, values, bad, cell, other):
    problems = _reject(store, {param: {"values": values}})
    _has(problems, bad, cell, None, other)


def test_shift_schedule_compared_on_different_axes(store):
    # Down 2->1 on its own pedal axis: at 50 % it is 20 km/h; 1->2 interpolates to 21.5 there -> fine,
    # at 70 % it is 27 km/h against 26 km/h for 1->2 -> the cell at 70 % is named.
    problems = _reject(store, {"SHFT_Dn21_kmh": {"x": [0.0, 50.0, 70.0, 100.0], "values": [6.0, 20.0, 27.0, 21.0]}})
    assert [(p.parameter, p.cell) for p in problems] == [("SHFT_Dn21_kmh", [2])]
    # ... and a breakpoint of the upper line between the lower's breakpoints is checked as well:
    # 1->2 dips to 9 km/h at 30 %, where 2->1 interpolates to 9.5 km/h.
    problems = _reject(store, {"SHFT_Up12_kmh": {"x": [0.0, 30.0, 100.0], "values": [12.0, 9.0, 31.0]}})
    assert ("SHFT_Up12_kmh", [1]) in [(p.parameter, p.cell) for p in problems]


def test_fuzzy_set_not_ordered(store, dataset):
    fz = dataset.fuzzy.model_copy(deep=True)
    fz.mass.sets[1].a, fz.mass.sets[1].b = 15000.0, 14400.0
    problems = _reject(store, fuzzy=fz)
    _has(problems, "fuzzy.mass", [1], None, "a <= b <= c")


def test_fuzzy_set_outside_universe(store, dataset):
    fz = dataset.fuzzy.model_copy(deep=True)
    fz.grade.sets[2].c = 0.3
    problems = _reject(store, fuzzy=fz)
    _has(problems, "fuzzy.grade", [2], None, "universe")


def test_rule_table_names_unknown_set(store, dataset):
    fz = dataset.fuzzy.model_copy(deep=True)
    fz.rules[2][1] = "HUGE"
    problems = _reject(store, fuzzy=fz)
    _has(problems, "fuzzy.rules", [2, 1], None, "'HUGE'")


def test_rule_table_incomplete(store, dataset):
    fz = dataset.fuzzy.model_copy(deep=True)
    fz.rules[1] = ["S", "M"]
    problems = _reject(store, fuzzy=fz)
    _has(problems, "fuzzy.rules", [1, 2], None, "one entry per mass set")
    fz.rules = fz.rules[:2]
    problems = _reject(store, fuzzy=fz)
    _has(problems, "fuzzy.rules", [2, 0], None, "one row per gradient set")


def test_derived_parameter_cannot_be_edited(store, dataset):
    values = [[v + 1.0 for v in row] for row in dataset.parameters["FZY_OffsetMap"].values]
    problems = _reject(store, {"FZY_OffsetMap": {"values": values}})
    _has(problems, "FZY_OffsetMap", None, None, "derived")
    problems = _reject(store, {"FZY_OffsetMap": None})
    _has(problems, "FZY_OffsetMap", None, None, "derived")


def test_invalid_parameter_name(store):
    problems = _reject(store, {"2bad name": {"kind": "scalar", "values": 1.0}})
    _has(problems, "2bad name", None, None, "invalid name")


def test_reserved_fuzzy_names(store):
    problems = _reject(store, {"FZY_Rules": {"kind": "scalar", "values": 1.0}})
    _has(problems, "FZY_Rules", None, None, "reserved")
