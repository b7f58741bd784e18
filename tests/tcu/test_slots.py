"""The state layouts are built from named slots (``backend.tcu.slots``), not from offsets added by hand."""

from __future__ import annotations

import pytest

from backend.tcu import estimator_state
from backend.tcu.slots import Slots


def test_slots_are_laid_out_in_order_and_named_once():
    layout = Slots()
    assert layout.add("a") == 0
    assert layout.add("ring", 6 * 16) == 1
    assert layout.add("b") == 97
    assert layout.size == 98
    assert layout.span("ring") == (1, 97)
    with pytest.raises(ValueError, match="'a' is already"):
        layout.add("a")
    with pytest.raises(ValueError, match="at least 1"):
        layout.add("c", 0)


def test_the_estimators_state_is_its_slots_and_nothing_else():
    layout = estimator_state.layout
    spans = sorted(layout.names.values())
    assert spans[0][0] == 0
    assert all(a + n == b for (a, n), (b, _) in zip(spans, spans[1:], strict=False))  # no gap, no overlap
    assert sum(n for _, n in spans) == estimator_state.EST_STATE_SIZE
    assert isinstance(estimator_state.E_MASS_LAG, int)  # a plain int: numba takes it as a compile-time global
