"""The ShiftCal web application: REST API under ``/api``, the dashboard at ``/``.

``uvicorn backend.main:app`` serves it; ``shiftcal serve`` calls :func:`serve`.  Settings come from the
environment (``SHIFTCAL_*``, see :mod:`backend.settings`).  On start the lifespan opens the database
(``SHIFTCAL_DATABASE_URL``: SQLite, or PostgreSQL for a team), creates or upgrades the schema, seeds
``paper-default`` into an empty store, starts the simulation and sweep services and warms the simulator
kernel in a background thread (start-up is not blocked by the numba compilation).

The parts live in :mod:`backend.app` (bootstrap, middleware, errors, static); this module assembles them.
"""

from __future__ import annotations

import asyncio
import logging
import time
from contextlib import asynccontextmanager

from fastapi import FastAPI
from sqlalchemy.engine import Engine

from backend.app.bootstrap import open_database, upgrade_changes
from backend.app.errors import document_errors, install_error_handlers
from backend.app.middleware import BodyLimit, Options
from backend.app.static import frontend_dir, mount_frontend, mount_offline_docs, offline_docs_dir, plotly_js
from backend.services.runner import package_version
from backend.settings import LOOPBACK_HOSTS, Settings, get_settings

log = logging.getLogger("shiftcal")

__all__ = ["BodyLimit", "app", "create_app", "frontend_dir", "plotly_js", "serve", "upgrade_changes"]

API_DESCRIPTION = """
Calibration of the shift strategy of an electric truck with a 3-speed AMT (Yue et al. 2024):
versioned calibrations, scenarios, simulation runs with exact calibration version and seed,
comparisons, sweeps.  Errors are JSON `{"detail": ...}` with a readable message.
"""

TAGS = [
    {"name": "health", "description": "liveness and readiness"},
    {"name": "calibrations", "description": "versioned calibration datasets, diffs, exports and imports"},
    {"name": "scenarios", "description": "built-in driving scenarios"},
    {"name": "simulations", "description": "simulation runs and their traces"},
    {"name": "comparisons", "description": "several runs side by side"},
    {"name": "sweeps", "description": "grids of runs in worker processes"},
    {"name": "auth", "description": "sign-in, the signed-in caller, personal API tokens"},
    {"name": "users", "description": "accounts and roles, the audit log, deletion (administrators)"},
]


def _startup_logging(s: Settings) -> float:
    """Start-up steps go to stderr at ``log_level`` when nothing else configured logging; the start time."""
    if not log.handlers and not logging.getLogger().handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("%(levelname)s:     %(name)s %(message)s"))
        log.addHandler(handler)
        log.setLevel(str(s.log_level).upper())
        log.propagate = False
    return time.perf_counter()


async def _log_when_ready(runner, t0: float) -> None:
    """Logs once the simulator is warm (or that it is unavailable)."""
    while True:
        state = str(getattr(runner, "simulator_state", "ready"))
        if state == "ready" or state.startswith("unavailable") or state == "cold":
            break
        await asyncio.sleep(0.2)
    if state == "ready":
        log.info("start-up: simulator ready, ShiftCal is ready (%.1f s)", time.perf_counter() - t0)
    elif state == "cold":
        log.info("start-up: ShiftCal is ready; the simulator compiles on the first run (warm-up off)")
    else:
        log.warning("start-up: simulator %s", state)


def _include_routers(app: FastAPI) -> None:
    from backend.api import (
        auth,
        calibration_views,
        calibrations,
        channels,
        comparisons,
        health,
        scenarios,
        simulations,
        sweeps,
        users,
    )

    app.include_router(calibration_views.router, prefix="/api")
    app.include_router(channels.router, prefix="/api")

    app.include_router(health.router, prefix="/api")
    app.include_router(auth.router, prefix="/api")
    app.include_router(users.router, prefix="/api")
    app.include_router(calibrations.router, prefix="/api")
    app.include_router(scenarios.router, prefix="/api")
    app.include_router(simulations.router, prefix="/api")
    app.include_router(comparisons.router, prefix="/api")
    app.include_router(sweeps.router, prefix="/api")


def create_app(settings: Settings | None = None, *, engine: Engine | None = None) -> FastAPI:
    """Build the application.

    Parameters
    ----------
    settings : Settings, optional
        Defaults to the environment (:func:`backend.settings.get_settings`), read at start-up.
    engine : Engine, optional
        Use this database engine instead of one made from ``settings.database_url`` (tests pass an
        in-memory engine with ``StaticPool``).
    """

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        from backend.services.runner import SimulationService
        from backend.services.sweeps import SweepManager

        s = settings or get_settings()
        app.state.settings = s
        t0 = _startup_logging(s)
        log.info("start-up: opening the database and applying migrations")
        app.state.engine = open_database(s, engine)
        log.info(
            "start-up: database %s ready (%.1f s)",
            app.state.engine.url.render_as_string(hide_password=True),
            time.perf_counter() - t0,
        )
        log.info(
            "start-up: starting the simulator (%s); the first start compiles the numeric core, "
            "about 30 s, later starts load it from the cache",
            f"{s.sim_processes} worker processes" if s.sim_processes else "in this process",
        )
        app.state.runner = SimulationService(
            app.state.engine,
            max_queued=s.max_queued_simulations,
            processes=s.sim_processes,
            threads=s.sim_threads,
            max_steps=s.max_sim_steps,
        )
        app.state.sweeps = SweepManager(
            app.state.engine,
            workers=s.sweep_workers,
            max_active=s.max_active_sweeps,
            resolver=app.state.runner.resolver,
            max_runs=s.max_sweep_runs,
        )
        app.state.sweeps.fail_orphans()
        await app.state.runner.start(warm_up=s.warm_up)
        ready_task = asyncio.create_task(_log_when_ready(app.state.runner, t0))
        log.info(
            "start-up: accepting requests (%.1f s); the simulator reports when it is ready", time.perf_counter() - t0
        )
        try:
            yield
        finally:
            ready_task.cancel()
            app.state.sweeps.shutdown()
            await app.state.runner.aclose()
            if engine is None:
                app.state.engine.dispose()

    from fastapi import Depends
    from starlette.middleware.trustedhost import TrustedHostMiddleware

    from backend.services.auth import authorize
    from backend.services.security import AuditTrail, OriginCheck, SecurityHeaders

    s0 = settings or get_settings()
    offline_docs = offline_docs_dir()
    app = FastAPI(
        title="ShiftCal",
        version=package_version(),
        description=API_DESCRIPTION,
        openapi_tags=TAGS,
        lifespan=lifespan,
        dependencies=[Depends(authorize)],
        # with the offline assets, /docs and /redoc are served by mount_offline_docs instead of FastAPI's
        docs_url=None if offline_docs else "/docs",
        redoc_url=None if offline_docs else "/redoc",
    )
    app.state.settings = s0
    if offline_docs:
        mount_offline_docs(app, offline_docs)
    app.add_middleware(BodyLimit, max_body_size=s0.max_upload_bytes)
    app.add_middleware(Options, api=app)
    app.add_middleware(AuditTrail)
    app.add_middleware(OriginCheck, allowed_origins=s0.allowed_origins)
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=s0.allowed_hosts or ["127.0.0.1"])
    app.add_middleware(SecurityHeaders)
    install_error_handlers(app)
    _include_routers(app)
    mount_frontend(app, s0)
    document_errors(app)
    return app


def serve(
    host: str = "127.0.0.1", port: int = 8000, *, workers: int | None = None, log_level: str | None = None
) -> None:
    """Run the server with uvicorn (``shiftcal serve``).

    Parameters
    ----------
    host, port : str, int
        Address to listen on.
    workers : int, optional
        uvicorn worker processes (default ``SHIFTCAL_WORKERS``, 1).
    """
    import uvicorn

    s = get_settings()
    if not s.auth_on and not _is_loopback(host):
        raise SystemExit(
            f"shiftcal serve: with SHIFTCAL_AUTH=off the server listens only on 127.0.0.1 "
            f"(single-user local use), not on {host!r}; turn sign-in on to serve other machines"
        )
    if s.auth_on and not _is_loopback(host) and set(s.allowed_hosts) <= set(LOOPBACK_HOSTS):
        log.warning(
            "listening on %s, but SHIFTCAL_ALLOWED_HOSTS only allows loopback names: set it to the "
            "server's host name(s)",
            host,
        )
    n = workers if workers is not None else s.workers
    uvicorn.run(
        "backend.main:app",
        host=host,
        port=port,
        workers=n if n > 1 else None,
        log_level=log_level or s.log_level,
        access_log=False,
    )


def _is_loopback(host: str) -> bool:
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


app = create_app()
