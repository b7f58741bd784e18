"""The vehicle simulator with the TCU in the loop.

>>> from backend.sim import simulate
>>> result = simulate("hill-10deg", strategy="baseline")
>>> result.summary["metrics"]["shift_count"]  # doctest: +SKIP
"""

from backend.sim.result import Shift, SimulationResult
from backend.sim.scenarios import Scenario, get_scenario, list_scenarios
from backend.sim.simulate import STRATEGIES, simulate

__all__ = ["simulate", "SimulationResult", "Shift", "Scenario", "get_scenario", "list_scenarios", "STRATEGIES"]
