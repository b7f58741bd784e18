"""``/api/simulations``: run the simulator on a scenario and a calibration version, list and fetch runs,
export their traces (JSON, CSV, MDF4)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Body, Query, Request, Response
from fastapi.responses import JSONResponse

from backend.api.calibration_schemas import Responses
from backend.api.deps import SessionDep
from backend.api.paths import RunId
from backend.services import exports
from backend.services.auth import Actor
from backend.services.errors import InvalidRequest
from backend.services.runner import run_info
from backend.services.schemas import RunInfo, SimulationRequest
from calib_store.runs import SimulationRun, decode_trace, get_run, get_trace_blob, list_runs, trace_columns

router = APIRouter(prefix="/simulations", tags=["simulations"])


_EXAMPLES = {
    "hill_baseline": {
        "summary": "10° hill, 22 t, baseline schedule",
        "value": {
            "scenario": "hill-10deg",
            "calibration": "paper-default",
            "strategy": "baseline",
            "mass_kg": 22000,
            "seed": 0,
            "noise": True,
        },
    },
    "hill_adaptive": {
        "summary": "10° hill, 22 t, mass/gradient estimation and fuzzy offset",
        "value": {
            "scenario": "hill-10deg",
            "calibration": "paper-default",
            "strategy": "adaptive",
            "mass_kg": 22000,
            "seed": 0,
            "noise": True,
        },
    },
    "custom": {
        "summary": "inline custom scenario",
        "value": {
            "scenario": {
                "title": "5 % ramp",
                "duration_s": 60,
                "dt_s": 0.01,
                "mass_kg": 22000,
                "grade": {"t_s": [0, 10, 20], "grade_sin": [0, 0.05, 0.05]},
                "pedal": {"t_s": [0, 2], "pedal_pct": [0, 80]},
            },
            "calibration": "paper-default",
            "strategy": "baseline",
            "seed": 1,
            "noise": True,
        },
    },
}

_ERRORS: Responses = {
    404: {"description": "unknown scenario, calibration or version"},
    422: {"description": "invalid request; the message names the field"},
    501: {"description": "strategy not implemented by the simulator yet"},
    503: {"description": "simulation queue full (see Retry-After)"},
}


@router.post(
    "",
    operation_id="create_simulation",
    status_code=201,
    response_model=RunInfo,
    responses=_ERRORS,
    summary="Run a simulation",
)
async def create_simulation(
    request: Request,
    body: Annotated[SimulationRequest, Body(openapi_examples=_EXAMPLES)],
    actor: Actor,
):
    """Simulate ``scenario`` (a built-in id or an inline scenario) with an exact calibration version
    (head when ``version`` is omitted), store the run and its trace, and answer its id and summary.

    The run records the calibration version, its content hash and the seed: posting the same request
    again gives the identical trace."""
    info, timings = await request.app.state.runner.submit(body, created_by=actor.name)
    timing = ", ".join(f"{k};dur={v:.1f}" for k, v in timings.items())
    return JSONResponse(info.model_dump(mode="json"), status_code=201, headers={"Server-Timing": timing})


@router.get("", operation_id="list_simulations", response_model=list[RunInfo], summary="List runs")
def list_simulations(
    session: SessionDep,
    calibration: Annotated[str | None, Query(max_length=128, description="only runs of this calibration")] = None,
    version: Annotated[int | None, Query(ge=1, le=2**31 - 1, description="only runs of this version")] = None,
    scenario: Annotated[str | None, Query(max_length=64, description="only runs of this scenario id")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=2**31 - 1)] = 0,
):
    """Stored runs, newest first, with their summaries."""
    runs = list_runs(session, calibration=calibration, version=version, scenario=scenario, limit=limit, offset=offset)
    return [run_info(r) for r in runs]


def load_run(session, run_id: int) -> SimulationRun:
    return get_run(session, run_id)


def load_trace(session, run_id: int, columns: list[str] | None = None) -> dict:
    """The decoded trace of run ``run_id`` (``t_s`` first); 422 naming unknown columns."""
    blob = get_trace_blob(session, run_id)
    if columns is not None:
        available = trace_columns(blob)
        unknown = [c for c in columns if c not in available]
        if unknown:
            raise InvalidRequest(f"columns: unknown column(s) {unknown}; available: {available}")
        columns = ["t_s"] + [c for c in dict.fromkeys(columns) if c != "t_s"]
    return decode_trace(blob, columns)


def parse_columns(columns: str | None) -> list[str] | None:
    if columns is None or not columns.strip():
        return None
    return [c.strip() for c in columns.split(",") if c.strip()]


@router.get(
    "/{run_id}",
    operation_id="get_simulation",
    response_model=RunInfo,
    responses={404: {"description": "unknown run"}},
    summary="One run",
)
def get_simulation(run_id: RunId, session: SessionDep):
    """The run's inputs (scenario, exact calibration version, strategy, mass, seed, noise) and summary."""
    return run_info(load_run(session, run_id))


@router.get(
    "/{run_id}/trace",
    operation_id="get_trace",
    summary="The run's trace (JSON, CSV or MDF4)",
    responses={
        200: {
            "content": {"application/json": {}, "text/csv": {}, "application/octet-stream": {}},
            "description": "json: `{run_id, columns, units, n, data: {col: [...]}}`; csv and mf4 as downloads",
        },
        404: {"description": "unknown run"},
        422: {"description": "unknown column or format"},
    },
)
def get_trace(
    run_id: RunId,
    session: SessionDep,
    format: Annotated[Literal["json", "csv", "mf4"], Query(description="json, csv or mf4 (MDF 4.10)")] = "json",
    columns: Annotated[
        str | None, Query(max_length=2000, description="comma-separated column names", examples=["speed_kmh,gear"])
    ] = None,
):
    """The stored trace: time ``t_s`` (s) and one column per signal (units in the names, e.g.
    ``speed_kmh``).  ``mf4`` is an ASAM MDF 4.10 file (written with asammdf) for measurement tools."""
    trace = load_trace(session, run_id, parse_columns(columns))
    if format == "json":
        return Response(exports.trace_json(run_id, trace), media_type="application/json")
    filename = f"run_{run_id}.{format}"
    headers = {"Content-Disposition": f'attachment; filename="{filename}"'}
    if format == "csv":
        return Response(exports.trace_csv(trace), media_type="text/csv", headers=headers)
    run = load_run(session, run_id)
    comment = (
        f"ShiftCal run {run_id}: scenario {run.scenario_id or 'custom'}, calibration "
        f"{run.calibration} v{run.version}, strategy {run.strategy}, seed {run.seed}"
    )
    return Response(exports.trace_mf4(trace, comment=comment), media_type="application/octet-stream", headers=headers)
