"""``/api/sweeps``: grids of runs (masses × peak grades × strategies) in worker processes, with progress
as JSON and as server-sent events."""

from __future__ import annotations

import asyncio
import json
import time
from typing import Annotated

from fastapi import APIRouter, Body, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import StreamingResponse

from backend.api.paths import SweepId
from backend.services.auth import Actor
from backend.services.schemas import SweepCreated, SweepRequest, SweepStatus, SweepSummary
from backend.services.sweeps import sweep_view

router = APIRouter(prefix="/sweeps", tags=["sweeps"])


POLL_S = 0.25
KEEPALIVE_S = 15.0

_EXAMPLES = {
    "hill_grid": {
        "summary": "hill-10deg, 3 masses × 3 peak grades × both strategies (18 runs)",
        "value": {
            "scenario": "hill-10deg",
            "calibration": "paper-default",
            "masses_kg": [6800, 14400, 22000],
            "peak_grades_deg": [4, 7, 10],
            "strategies": ["baseline", "adaptive"],
            "seed": 0,
            "noise": True,
        },
    }
}


@router.post(
    "",
    operation_id="create_sweep",
    status_code=202,
    response_model=SweepCreated,
    summary="Start a sweep",
    responses={
        404: {"description": "unknown scenario, calibration or version"},
        422: {"description": "invalid grid (at most 2,000 runs)"},
        503: {"description": "sweep queue full (see Retry-After)"},
    },
)
def create_sweep(request: Request, body: Annotated[SweepRequest, Body(openapi_examples=_EXAMPLES)], actor: Actor):
    """Queue the grid ``masses_kg × peak_grades_deg × strategies`` on ``scenario`` (its gradient profile
    scaled to each peak grade); answers 202 with the sweep id at once.  Poll ``GET /api/sweeps/{id}``
    or stream ``GET /api/sweeps/{id}/events``."""
    job = request.app.state.sweeps.submit(body, created_by=actor.name)
    return {"id": job.id, "total": job.total}


@router.get("", operation_id="list_sweeps", response_model=list[SweepSummary], summary="Past sweeps, newest first")
def list_sweeps(
    request: Request,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=2**31 - 1)] = 0,
):
    """Every sweep with its calibration, exact version, scenario, grid and status (no cells: see
    ``GET /api/sweeps/{id}``)."""
    out = []
    for job in request.app.state.sweeps.recent(limit=limit, offset=offset):
        view = sweep_view(job)
        view.pop("cells", None)
        out.append(view)
    return out


@router.get(
    "/{sweep_id}",
    operation_id="get_sweep",
    response_model=SweepStatus,
    summary="Sweep progress",
    responses={404: {"description": "unknown sweep"}},
)
def get_sweep(request: Request, sweep_id: SweepId):
    """Status and progress (``done``/``total``); when ``done``, the grid of cells with their metrics."""
    return sweep_view(request.app.state.sweeps.job(sweep_id))


def _sse(event: str, data: dict) -> bytes:
    return f"event: {event}\ndata: {json.dumps(data)}\n\n".encode()


@router.get(
    "/{sweep_id}/events",
    operation_id="sweep_events",
    summary="Sweep progress as server-sent events",
    response_class=StreamingResponse,
    responses={
        200: {
            "content": {
                "text/event-stream": {
                    "example": 'event: progress\ndata: {"done": 4, "total": 18}\n\n'
                    'event: done\ndata: {"status": "done", "done": 18, '
                    '"total": 18, "error": null}\n\n'
                }
            },
            "description": "`progress` events `{done, total}`, then one `done` event `{status, done, total, "
            "error}` (status `done` or `failed`), then the stream ends.",
        },
        404: {"description": "unknown sweep"},
    },
)
async def sweep_events(request: Request, sweep_id: SweepId):
    """A ``text/event-stream``: ``progress`` whenever ``done`` changes, a final ``done`` event."""
    sweeps = request.app.state.sweeps
    job = await run_in_threadpool(sweeps.job, sweep_id)

    async def stream():
        last = None
        last_sent = time.monotonic()
        current = job
        while True:
            state = (current.status, current.done)
            if state != last:
                yield _sse("progress", {"done": current.done, "total": current.total})
                last = state
                last_sent = time.monotonic()
            if current.status in ("done", "failed"):
                yield _sse(
                    "done",
                    {"status": current.status, "done": current.done, "total": current.total, "error": current.error},
                )
                return
            if time.monotonic() - last_sent > KEEPALIVE_S:
                yield b": keep-alive\n\n"
                last_sent = time.monotonic()
            if await request.is_disconnected():
                return
            await asyncio.sleep(POLL_S)
            current = await run_in_threadpool(sweeps.get, sweep_id)
            if current is None:
                return

    return StreamingResponse(
        stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"}
    )
