"""``GET /api/health``: liveness and readiness of the server."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from sqlalchemy import text

from backend.services.schemas import Health

router = APIRouter(prefix="/health", tags=["health"])


def _db_ok(engine) -> str:
    try:
        with engine.connect() as conn:
            conn.execute(text("SELECT 1"))
    except Exception as exc:  # noqa: BLE001 - reported, not raised
        import logging

        logging.getLogger("shiftcal").error("database health check failed", exc_info=exc)
        return f"error: {type(exc).__name__} (see the server log)"
    return "ok"


@router.get(
    "",
    operation_id="health",
    response_model=Health,
    summary="Server health",
    responses={503: {"model": Health, "description": "the database is not reachable"}},
)
async def health(request: Request):
    """``status`` is ``ok`` when the database answers; ``simulator`` tells whether the numba kernel is
    warm (``ready``), still compiling (``warming``) or failed to load."""
    state = request.app.state
    db = await run_in_threadpool(_db_ok, state.engine)
    body = Health(
        status="ok" if db == "ok" else "degraded",
        version=state.runner.version,
        database=db,
        simulator=state.runner.simulator_state,
        queued_simulations=state.runner.in_flight,
    )
    return JSONResponse(body.model_dump(), status_code=200 if db == "ok" else 503)
