"""``GET /api/simulations/{id}/channels``: the signals a stored run's trace holds (the compare view's
channel list)."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel

from backend.api.deps import SessionDep
from backend.api.paths import RunId
from calib_store.runs import get_trace_blob, trace_columns

router = APIRouter(prefix="/simulations", tags=["simulations"])


class Channels(BaseModel):
    run: int
    columns: list[str]


@router.get(
    "/{run_id}/channels",
    operation_id="simulation_channels",
    response_model=Channels,
    summary="The signals of a run's trace",
    responses={404: {"description": "unknown run"}},
)
def get_channels(run_id: RunId, session: SessionDep):
    """Every column of the run's stored trace (``t_s`` first), in the order the simulator wrote them."""
    return {"run": run_id, "columns": list(trace_columns(get_trace_blob(session, run_id)))}
