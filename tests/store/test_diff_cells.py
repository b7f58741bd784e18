"""The per-cell diff of calib_store.diff: numbers compared as one mask (NaN equals NaN), other cells one by
one, reading order, paging, and the summary of new − old."""

from __future__ import annotations

import math

import pytest

from calib_store.diff import diff_parameter
from calib_store.model import Parameter


def _map(values, name="M"):
    ny, nx = len(values), len(values[0])
    return Parameter(name=name, kind="map", x=list(range(nx)), y=list(range(ny)), values=values)


def test_nan_equals_nan_and_a_nan_that_became_a_number_is_listed_but_not_summed():
    nan = math.nan
    a = _map([[1.0, nan, 3.0], [nan, 5.0, 6.0]])
    b = _map([[1.0, nan, 3.5], [4.0, 5.0, 5.0]])
    ch = diff_parameter(a, b)
    assert [c.cell for c in ch.cells] == [[0, 2], [1, 0], [1, 2]]  # reading order
    assert ch.cell_count == 3
    assert ch.delta.count == 2  # NaN → 4.0 has no Δ
    assert ch.delta.max_abs == pytest.approx(1.0) and ch.delta.mean == pytest.approx(-0.25)
    assert ch.delta.min == pytest.approx(-1.0) and ch.delta.max == pytest.approx(0.5)
    assert diff_parameter(_map([[nan, 1.0]]), _map([[nan, 1.0]])) is None


def test_paging_lists_a_window_of_the_same_order():
    a = _map([[float(i + 10 * j) for i in range(10)] for j in range(10)])
    b = _map([[float(i + 10 * j) + (1.0 if (i + j) % 3 == 0 else 0.0) for i in range(10)] for j in range(10)])
    full = diff_parameter(a, b)
    assert full.cell_count == len(full.cells) == sum(1 for j in range(10) for i in range(10) if (i + j) % 3 == 0)
    page = diff_parameter(a, b, max_cells=5, cells_offset=7)
    assert [c.model_dump() for c in page.cells] == [c.model_dump() for c in full.cells[7:12]]
    assert page.cell_count == full.cell_count and page.cells_offset == 7 and page.delta == full.delta
    assert diff_parameter(a, b, max_cells=5, cells_offset=10_000).cells == []
    with pytest.raises(ValueError, match="max_cells"):
        diff_parameter(a, b, max_cells=-1)
    with pytest.raises(ValueError, match="cells_offset"):
        diff_parameter(a, b, cells_offset=-1)


def test_booleans_and_texts_have_no_summary():
    b = diff_parameter(
        Parameter(name="B", kind="boolean", values=True), Parameter(name="B", kind="boolean", values=False)
    )
    assert [(c.cell, c.old, c.new) for c in b.cells] == [([], True, False)] and b.cell_count == 1 and b.delta is None
    t = diff_parameter(Parameter(name="T", kind="text", values="abc"), Parameter(name="T", kind="text", values="abd"))
    assert [(c.cell, c.old, c.new) for c in t.cells] == [([], "abc", "abd")] and t.delta is None


def test_a_shape_change_carries_the_whole_values():
    ch = diff_parameter(_map([[1.0, 2.0]]), _map([[1.0, 2.0], [3.0, 4.0]]))
    assert ch.cells == [] and ch.cell_count == 0 and ch.old == [[1.0, 2.0]] and ch.new == [[1.0, 2.0], [3.0, 4.0]]
