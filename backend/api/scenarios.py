"""``/api/scenarios``: the built-in driving scenarios with their gradient, pedal and brake profiles."""

from __future__ import annotations

from fastapi import APIRouter, Path

from backend.api.calibration_schemas import Responses
from backend.services import scenarios as scen
from backend.services.schemas import ScenarioDetail, ScenarioInfo
from backend.sim import scenarios as sim_scenarios

router = APIRouter(prefix="/scenarios", tags=["scenarios"])

_NOT_FOUND: Responses = {
    404: {
        "description": "unknown scenario id",
        "content": {
            "application/json": {"example": {"detail": "scenario: unknown scenario 'x' (known: hill-10deg, ...)"}}
        },
    }
}


@router.get("", operation_id="list_scenarios", response_model=list[ScenarioInfo], summary="List the built-in scenarios")
def list_scenarios():
    """Every built-in scenario (id, title, description, default mass, duration and step)."""
    return [scen.info(s) for s in sim_scenarios.list_scenarios()]


@router.get(
    "/{scenario_id}",
    operation_id="get_scenario",
    response_model=ScenarioDetail,
    responses=_NOT_FOUND,
    summary="One scenario with its profiles",
)
def get_scenario(scenario_id: str = Path(max_length=64, examples=["hill-10deg"])):
    """The scenario with its gradient (sin α over time, s, or over distance, m: `grade` or `grade_over_distance`),
    pedal (%) and brake (%) profiles over time (s)."""
    return scen.detail(scen.get_builtin(scenario_id))
