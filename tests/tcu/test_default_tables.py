"""The default gradient tables pasted into ``backend.tcu.estimator_tables`` are what their generator makes of
today's estimators (issue 29, item 3).

The tables are fitted on simulated runs of the TCU in the loop (``backend.sim.autocal``), so a change of the
estimators or of their defaults changes them; pasted, they would go on as they were.  Here the generator
runs with the very setting the pasted tables came from (``estimator_tables.GENERATOR``: the default sweep,
about a minute) and its output is compared with what is pasted, at the precision it is pasted with.
"""

from __future__ import annotations

import numpy as np
import pytest

from backend.sim import autocal
from backend.tcu import estimator_tables


def _pasted() -> autocal.AutocalResult:
    return autocal.AutocalResult(
        parameters=[],
        comp_mps2=np.asarray(estimator_tables._AUTOCAL_COMP, dtype=float),
        grade_sin=np.asarray(estimator_tables._AUTOCAL_GRADE, dtype=float),
    )


def test_the_pasted_tables_are_printed_as_the_generator_prints_them():
    """The comparison below is of text: the pasted literals read back and printed again are themselves."""
    src = autocal.defaults_source(_pasted())
    ns: dict[str, object] = {}
    exec(src, ns)  # noqa: S102  (our own generator's literals)
    assert ns["_AUTOCAL_COMP"] == estimator_tables._AUTOCAL_COMP
    assert ns["_AUTOCAL_GRADE"] == estimator_tables._AUTOCAL_GRADE
    assert estimator_tables.GENERATOR == "shiftcal autocal --print-defaults"


@pytest.mark.slow
def test_the_pasted_tables_are_what_the_generator_makes_today():
    made = autocal.autocal(autocal.SweepSpec(), validate=False)  # what `shiftcal autocal --print-defaults` fits
    new, old = autocal.defaults_source(made), autocal.defaults_source(_pasted())
    if new != old:
        changed = [
            f"{a.strip()} -> {b.strip()}" for a, b in zip(old.splitlines(), new.splitlines(), strict=True) if a != b
        ]
        pytest.fail(
            "the default gradient tables are stale: regenerate them with `shiftcal autocal --print-defaults` and "
            "paste into backend/tcu/estimator_tables.py\nchanged rows:\n" + "\n".join(changed) + "\n\nnew:\n" + new
        )
