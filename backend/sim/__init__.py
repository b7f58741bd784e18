"""The vehicle simulator with the TCU in the loop.

>>> from backend.sim import simulate
>>> result = simulate("hill-10deg", strategy="baseline")
>>> result.summary["metrics"]["shift_count"]  # doctest: +SKIP

The names below are loaded on first use, so that importing a light module of the package (``cycles``,
``scenarios``) does not load the compiled loop.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_EXPORTS = {
    "simulate": "backend.sim.simulation",
    "STRATEGIES": "backend.sim.simulation",
    "SimulationResult": "backend.sim.result",
    "Shift": "backend.sim.result",
    "Scenario": "backend.sim.scenarios",
    "DistanceProfile": "backend.sim.road",
    "get_scenario": "backend.sim.scenarios",
    "list_scenarios": "backend.sim.scenarios",
}
__all__ = [
    "simulate",
    "STRATEGIES",
    "SimulationResult",
    "Shift",
    "Scenario",
    "DistanceProfile",
    "get_scenario",
    "list_scenarios",
]

if TYPE_CHECKING:
    from backend.sim.result import Shift, SimulationResult
    from backend.sim.road import DistanceProfile
    from backend.sim.scenarios import Scenario, get_scenario, list_scenarios
    from backend.sim.simulation import STRATEGIES, simulate


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'backend.sim' has no attribute {name!r}") from None
    return getattr(importlib.import_module(module), name)
