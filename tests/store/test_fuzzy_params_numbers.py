"""The fuzzy system read back from its reserved ``FZY_*`` parameters (DCM/CDF import): a text or a switch where
a number belongs is a problem naming the parameter, not an exception, and the round trip is exact."""

from __future__ import annotations

import pytest

from backend.tcu.fuzzy import default_fuzzy_system
from calib_store.formats.fuzzy_params import fuzzy_to_parameters, parameters_to_fuzzy
from calib_store.model import Parameter


def _params() -> dict[str, Parameter]:
    return {p.name: p for p in fuzzy_to_parameters(default_fuzzy_system())}


def test_round_trip_is_exact():
    fuzzy, problems = parameters_to_fuzzy(_params())
    assert problems == []
    assert fuzzy == default_fuzzy_system()


def test_other_numbers_are_read_as_given():
    params = _params()
    params["FZY_Mass_Universe"] = params["FZY_Mass_Universe"].model_copy(update={"values": [0.0, 30000.0]})
    fuzzy, problems = parameters_to_fuzzy(params)
    assert problems == [] and fuzzy is not None and fuzzy.mass.universe == (0.0, 30000.0)


@pytest.mark.parametrize(
    ("name", "kind", "values"),
    [
        ("FZY_OutputResolution", "text", "fine"),
        ("FZY_OutputResolution", "boolean", True),
        ("FZY_Grade_Sets", "text", "a b c"),
    ],
)
def test_a_value_that_is_no_number_is_a_problem_naming_the_parameter(name, kind, values):
    params = _params()
    params[name] = params[name].model_copy(update={"kind": kind, "values": values})
    fuzzy, problems = parameters_to_fuzzy(params)
    assert fuzzy is None and len(problems) == 1
    assert name in problems[0], problems
