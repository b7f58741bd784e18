"""Shared axes in the dataset model (issue 15, item 1): links kept by the store, validation, diff,
history, the simulator conversion, and content hashes of datasets stored before the new fields."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from calib_store.axes import resolve_axes, users_of
from calib_store.model import Dataset, Parameter
from calib_store.store import (
    ValidationFailed,
    create_version,
    diff_versions,
    get_version,
    parameter_history,
)

PEDAL = [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]


@pytest.fixture
def linked(store):
    """``cal`` v2: axis ``AX_Pedal``, a curve and a map that use it (x of the curve, y of the map)."""
    create_version(
        store,
        "cal",
        base_version=1,
        author="a",
        changes={
            "AX_Pedal": {"kind": "axis", "values": PEDAL, "unit": "%"},
            "LNK_Curve": {"kind": "curve", "values": [1.0, 2, 3, 4, 5, 6], "x_ref": "AX_Pedal", "x_axis": "com"},
            "LNK_Map": {
                "kind": "map",
                "x": [0.0, 1.0],
                "values": [[float(i), float(i + 1)] for i in range(6)],
                "y_ref": "AX_Pedal",
            },
        },
    )
    return store


def test_a_linked_table_gets_the_breakpoints_of_its_axis(linked):
    ds = get_version(linked, "cal", 2)[1]
    assert ds.parameters["LNK_Curve"].x == PEDAL and ds.parameters["LNK_Map"].y == PEDAL
    assert users_of(ds, "AX_Pedal") == [("LNK_Curve", "x"), ("LNK_Map", "y")]


def test_editing_the_axis_changes_every_table_diff_and_history(linked):
    new = [0.0, 10.0, 30.0, 50.0, 90.0, 100.0]
    create_version(linked, "cal", base_version=2, author="b", changes={"AX_Pedal": {"values": new}})
    ds = get_version(linked, "cal", 3)[1]
    assert ds.parameters["LNK_Curve"].x == new and ds.parameters["LNK_Map"].y == new
    d = diff_versions(linked, "cal", 2, 3)
    by = {c.parameter: c for c in d.changed}
    assert set(by) == {"AX_Pedal", "LNK_Curve", "LNK_Map"}
    assert by["LNK_Curve"].shared_axes == {"x": "AX_Pedal"} and by["LNK_Map"].shared_axes == {"y": "AX_Pedal"}
    assert [c.index for c in by["LNK_Curve"].axis_changes] == [1, 2, 3, 4]
    assert [h.version for h in parameter_history(linked, "cal", "LNK_Curve")][-1] == 3


def test_a_direct_edit_of_a_linked_axis_is_refused_naming_both(linked):
    with pytest.raises(ValidationFailed) as exc:
        create_version(linked, "cal", base_version=2, author="b", changes={"LNK_Curve": {"x": [0.0, 1, 2, 3, 4, 5]}})
    p = exc.value.problems[0]
    assert (p.parameter, p.axis) == ("LNK_Curve", "x") and "AX_Pedal" in p.message


def test_unlinking_keeps_the_breakpoints(linked):
    create_version(linked, "cal", base_version=2, author="b", changes={"LNK_Curve": {"x_ref": None, "x_axis": "std"}})
    create_version(linked, "cal", base_version=3, author="b", changes={"AX_Pedal": {"values": [0.0, 1, 2, 3, 4, 5]}})
    ds = get_version(linked, "cal", 4)[1]
    assert ds.parameters["LNK_Curve"].x == PEDAL and ds.parameters["LNK_Map"].y == [0.0, 1, 2, 3, 4, 5]


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"AX_Pedal": None}, ["'AX_Pedal'", "not in the dataset"]),
        ({"AX_Pedal": {"values": [0.0, 50.0, 100.0]}}, ["6 values", "'AX_Pedal' has 3 breakpoints"]),
        ({"LNK_Curve": {"x_ref": "VEH_Mass0_kg"}}, ["'VEH_Mass0_kg'", "scalar", "not a shared axis"]),
    ],
)
def test_plausibility_names_the_table_when_its_axis_is_missing_or_does_not_fit(linked, change, words):
    with pytest.raises(ValidationFailed) as exc:
        create_version(linked, "cal", base_version=2, author="b", changes=change)
    msgs = [p.message for p in exc.value.problems if p.parameter == "LNK_Curve"]
    assert any(all(w in m for w in words) for m in msgs), msgs


def test_a_shared_axis_must_be_increasing(linked):
    with pytest.raises(ValidationFailed) as exc:
        create_version(
            linked, "cal", base_version=2, author="b", changes={"AX_Pedal": {"values": [0.0, 20, 20, 60, 80, 100]}}
        )
    assert any(p.parameter == "AX_Pedal" and p.cell == [2] for p in exc.value.problems)


def test_simulator_conversion_runs_on_the_shared_axis():
    from backend.tcu.calibration import from_dataset
    from backend.tcu.defaults import paper_default_dataset

    ds = paper_default_dataset()
    up = ds.parameters["SHFT_Up12_kmh"]
    axis = Parameter(name="AX_ShiftPedal", kind="axis", values=list(up.x), unit=up.unit_x)
    params = dict(ds.parameters)
    params["AX_ShiftPedal"] = axis
    moved = [v + 1.0 for v in up.x[:-1]] + [up.x[-1]]
    # a stale copy of the breakpoints in the table: the conversion uses the axis parameter
    params["SHFT_Up12_kmh"] = up.model_copy(update={"x_ref": "AX_ShiftPedal", "x": moved})
    linked = ds.model_copy(update={"parameters": params})
    assert resolve_axes(linked).parameters["SHFT_Up12_kmh"].x == up.x
    for got, want in zip(from_dataset(linked).schedule, from_dataset(ds).schedule, strict=True):
        np.testing.assert_array_equal(got, want)
    params["SHFT_Up12_kmh"] = up.model_copy(update={"x_ref": "AX_Gone"})
    with pytest.raises(ValueError, match="SHFT_Up12_kmh.*AX_Gone"):
        from_dataset(ds.model_copy(update={"parameters": params}))


def _legacy_hash(ds: Dataset) -> str:
    """The content hash as computed before issue 15 (the fields of schema 2 only)."""
    old_fields = (
        "name",
        "kind",
        "description",
        "group",
        "unit",
        "unit_x",
        "unit_y",
        "x_label",
        "y_label",
        "x",
        "y",
        "values",
        "min",
        "max",
        "derived",
    )
    canon = {
        "parameters": {k: {f: getattr(ds.parameters[k], f) for f in old_fields} for k in sorted(ds.parameters)},
        "fuzzy": ds.fuzzy.model_dump() if ds.fuzzy is not None else None,
    }
    blob = json.dumps(canon, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def test_content_hash_of_datasets_without_new_fields_is_unchanged(store):
    from backend.tcu.defaults import paper_default_dataset
    from calib_store.hashing import content_hash

    for ds in (get_version(store, "cal", 1)[1], paper_default_dataset()):
        assert ds.content_hash() == _legacy_hash(ds) == content_hash(ds)[0]
        assert get_version(store, "cal", 1)[0].content_hash == _legacy_hash(get_version(store, "cal", 1)[1])
