"""The ShiftCal web application: REST API under ``/api``, the dashboard at ``/``.

``uvicorn backend.main:app`` serves it; ``shiftcal serve`` calls :func:`serve`.  Settings come from the
environment (``SHIFTCAL_*``, see :mod:`backend.settings`).  On start the lifespan opens the database
(``SHIFTCAL_DATABASE_URL``), creates or upgrades the schema, seeds ``paper-default`` into an empty
store, starts the simulation and sweep services and warms the simulator kernel in a background thread
(start-up is not blocked by the numba compilation).
"""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager, contextmanager
from pathlib import Path

from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlmodel import Session, SQLModel

from backend.settings import LOOPBACK_HOSTS, Settings, get_settings

log = logging.getLogger("shiftcal")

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


def frontend_dir(settings: Settings) -> Path:
    """The dashboard folder: ``SHIFTCAL_FRONTEND_DIR``, else ``frontend/`` beside the package, else ./frontend."""
    if settings.frontend_dir:
        return Path(settings.frontend_dir)
    beside = Path(__file__).resolve().parents[1] / "frontend"
    return beside if beside.is_dir() else Path.cwd() / "frontend"


def plotly_js() -> Path | None:
    """``plotly.min.js`` shipped inside the plotly Python package (no CDN at run time)."""
    try:
        import plotly
    except ImportError:  # pragma: no cover - plotly is a dependency
        return None
    path = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"
    return path if path.is_file() else None


def _open_database(settings: Settings, engine: Engine | None) -> Engine:
    """Engine, schema (store migrations + API tables) and the seed, serialised across worker processes."""
    from calib_store.db import init_db, make_engine
    from calib_store.runs import SimulationRun, SimulationTrace, SweepJob

    engine = engine if engine is not None else make_engine(settings.database_url)
    with _init_lock(engine):
        init_db(engine)
        # the API's own tables, in case the store did not create them (never the store's tables)
        SQLModel.metadata.create_all(
            engine, tables=[SimulationRun.__table__, SimulationTrace.__table__, SweepJob.__table__])
        _seed(engine)
        _upgrade_calibrations(engine)
        _first_start(engine, settings)
    return engine


def _first_start(engine: Engine, settings: Settings) -> None:
    """Sign-in on and no accounts: create ``admin`` and show a generated password once (stderr and log)."""
    import sys

    from backend.services.auth import ensure_admin
    from calib_store.accounts import ensure_owner_columns

    ensure_owner_columns(engine)
    generated = ensure_admin(engine, settings)
    if generated:
        msg = (f"ShiftCal first start: created the account 'admin' with the password  {generated}  "
               "(shown only this once; change it with 'shiftcal user passwd admin')")
        print(msg, file=sys.stderr, flush=True)
        log.warning("first start: created the account 'admin' (its generated password was printed on stderr)")


@contextmanager
def _init_lock(engine: Engine):
    """An exclusive file lock beside an SQLite file database (uvicorn workers start at the same time)."""
    db = engine.url.database if engine.url.get_backend_name() == "sqlite" else None
    if not db or db == ":memory:":
        yield
        return
    import fcntl

    lock_path = Path(db).expanduser().with_name(Path(db).name + ".init-lock")
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _seed(engine: Engine) -> None:
    import backend.sim  # noqa: F401  (import order: backend.tcu.defaults → estimators → backend.sim cycles)
    from backend.tcu.defaults import paper_default_dataset
    from calib_store import repository
    from calib_store.errors import AlreadyExists

    with Session(engine) as session:
        try:
            created = repository.seed_if_empty(session, paper_default_dataset())
        except (AlreadyExists, IntegrityError):  # another worker process seeded it at the same moment
            session.rollback()
            created = None
        except OperationalError as exc:  # locked by a concurrent seeder: it will have seeded
            session.rollback()
            log.warning("seeding skipped: %s", exc)
            created = None
    if created is not None:
        log.info("seeded calibration %r (v%s)", created.name, created.head_version)


def upgrade_changes(head, defaults) -> dict[str, dict]:
    """Parameters to add to a stored dataset so that this release's TCU can run it.

    A parameter this release introduced (absent from ``head``) comes in with its default; one whose
    kind or axes layout changed is replaced by the default. Derived parameters are recomputed by the
    store, and nothing else is touched: the engineer's values stay.
    """
    changes: dict[str, dict] = {}
    for name, p in defaults.parameters.items():
        if p.derived:
            continue
        old = head.parameters.get(name)
        if old is None:
            changes[name] = p.model_dump()
        elif old.kind != p.kind or (old.y is None) != (p.y is None):
            changes[name] = {k: v for k, v in p.model_dump().items() if k != "name"}
    return changes


def _upgrade_calibrations(engine: Engine) -> None:
    """Bring every stored calibration up to this release's parameter set, as a new version.

    Calibrations are never changed in place: each that lacks parameters gets a new version by
    ``ShiftCal`` naming what was added, so an upgrade is visible in the history and can be diffed.
    """
    import backend.sim  # noqa: F401  (import order, as in _seed)
    from backend.tcu.defaults import paper_default_dataset
    from backend.tcu.fuzzy import with_compiled_offset_map
    from calib_store import repository
    from calib_store.errors import StoreError

    defaults = paper_default_dataset()
    with Session(engine) as session:
        for cal in repository.list_calibrations(session):
            if not cal.head_version:
                continue
            info, head = repository.get_version(session, cal.name, cal.head_version)
            changes = upgrade_changes(head, defaults)
            if not changes:
                continue
            names = ", ".join(sorted(changes))
            try:
                v = repository.create_version(
                    session, cal.name, base_version=info.number, author="ShiftCal",
                    message=f"upgrade to ShiftCal {_version()}: parameters added or reshaped with defaults: {names}",
                    changes=changes, derive=with_compiled_offset_map)
            except StoreError as exc:  # a concurrent edit or an implausible combination: leave it as it is
                session.rollback()
                log.warning("calibration %r not upgraded: %s", cal.name, exc)
            else:
                log.info("calibration %r upgraded to v%s (%s)", cal.name, v.number, names)


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("shiftcal")
    except Exception:  # noqa: BLE001 - running from a source tree without metadata
        return "dev"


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
        app.state.engine = _open_database(s, engine)
        app.state.runner = SimulationService(app.state.engine, max_queued=s.max_queued_simulations,
                                             processes=s.sim_processes, threads=s.sim_threads,
                                             max_steps=s.max_sim_steps)
        app.state.sweeps = SweepManager(app.state.engine, workers=s.sweep_workers,
                                        max_active=s.max_active_sweeps, resolver=app.state.runner.resolver,
                                        max_runs=s.max_sweep_runs)
        app.state.sweeps.fail_orphans()
        await app.state.runner.start(warm_up=s.warm_up)
        try:
            yield
        finally:
            app.state.sweeps.shutdown()
            await app.state.runner.aclose()
            if engine is None:
                app.state.engine.dispose()

    from fastapi import Depends
    from starlette.middleware.trustedhost import TrustedHostMiddleware

    from backend.services.auth import authorize
    from backend.services.security import AuditTrail, OriginCheck, SecurityHeaders

    s0 = settings or get_settings()
    offline_docs = _offline_docs_dir()
    app = FastAPI(
        title="ShiftCal",
        version=_version(),
        description=API_DESCRIPTION,
        openapi_tags=TAGS,
        lifespan=lifespan,
        dependencies=[Depends(authorize)],
        **({"docs_url": None, "redoc_url": None} if offline_docs else {}),
    )
    app.state.settings = s0
    if offline_docs:
        _mount_offline_docs(app, offline_docs)
    app.add_middleware(BodyLimit, max_body_size=s0.max_upload_bytes)
    app.add_middleware(AuditTrail)
    app.add_middleware(OriginCheck, allowed_origins=s0.allowed_origins)
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=s0.allowed_hosts or ["127.0.0.1"])
    app.add_middleware(SecurityHeaders)
    _install_error_handlers(app)
    _include_routers(app)
    _mount_frontend(app, s0)
    return app


class BodyLimit:
    """413 as JSON for a request body larger than ``max_body_size`` bytes (uploads included).

    A declared ``Content-Length`` is checked before anything is read; a chunked body is counted as it
    is received and refused as soon as it passes the limit.
    """

    def __init__(self, app, max_body_size: int) -> None:
        self.app = app
        self.max_body_size = max_body_size

    def _too_large(self, size: int | None) -> JSONResponse:
        told = f"request body of {size} bytes" if size is not None else "request body"
        return JSONResponse({"detail": f"{told} exceeds the limit of {self.max_body_size} bytes"},
                            status_code=413)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        for key, value in scope.get("headers", ()):
            if key == b"content-length":
                try:
                    size = int(value)
                except ValueError:
                    size = -1
                if size < 0:
                    bad = JSONResponse({"detail": "invalid Content-Length header"}, status_code=400)
                    return await bad(scope, receive, send)
                if size > self.max_body_size:
                    return await self._too_large(size)(scope, receive, send)
                break
        total = 0
        started = False
        refused = False

        async def limited_receive():
            nonlocal total, refused
            if refused:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                total += len(message.get("body", b""))
                if total > self.max_body_size and not started:
                    refused = True
                    await self._too_large(None)(scope, receive, send)
                    return {"type": "http.disconnect"}
            return message

        async def tracking_send(message):
            nonlocal started
            if refused:
                return  # the 413 has been sent; drop whatever the app answers
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except Exception:
            if not refused:
                raise


def _offline_docs_dir() -> Path | None:
    """Swagger UI / ReDoc assets shipped by the ``fastapi-offline`` package (no CDN at run time)."""
    try:
        import fastapi_offline
    except ImportError:
        log.warning("fastapi-offline is not installed: /docs loads Swagger UI from a CDN")
        return None
    folder = Path(fastapi_offline.__file__).resolve().parent / "static"
    return folder if (folder / "swagger-ui-bundle.js").is_file() else None


def _mount_offline_docs(app: FastAPI, folder: Path) -> None:
    from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html

    app.mount("/vendor/docs", StaticFiles(directory=folder), name="vendor-docs")

    @app.get("/docs", include_in_schema=False)
    def swagger_ui():
        return get_swagger_ui_html(
            openapi_url=app.openapi_url, title="ShiftCal API",
            oauth2_redirect_url=app.swagger_ui_oauth2_redirect_url,
            swagger_js_url="/vendor/docs/swagger-ui-bundle.js", swagger_css_url="/vendor/docs/swagger-ui.css",
            swagger_favicon_url="/vendor/docs/favicon.png")

    @app.get(app.swagger_ui_oauth2_redirect_url, include_in_schema=False)
    def swagger_ui_redirect():
        return get_swagger_ui_oauth2_redirect_html()

    @app.get("/redoc", include_in_schema=False)
    def redoc():
        return get_redoc_html(openapi_url=app.openapi_url, title="ShiftCal API",
                              redoc_js_url="/vendor/docs/redoc.standalone.js",
                              redoc_favicon_url="/vendor/docs/favicon.png", with_google_fonts=False)


def _version() -> str:
    from backend.services.runner import package_version

    return package_version()


def _include_routers(app: FastAPI) -> None:
    from backend.api import auth, calibrations, comparisons, health, scenarios, simulations, sweeps, users

    app.include_router(health.router, prefix="/api")
    app.include_router(auth.router, prefix="/api")
    app.include_router(users.router, prefix="/api")
    app.include_router(calibrations.router, prefix="/api")
    app.include_router(scenarios.router, prefix="/api")
    app.include_router(simulations.router, prefix="/api")
    app.include_router(comparisons.router, prefix="/api")
    app.include_router(sweeps.router, prefix="/api")


def _mount_frontend(app: FastAPI, settings: Settings) -> None:
    folder = frontend_dir(settings)

    @app.get("/", include_in_schema=False)
    def index():
        page = folder / "index.html"
        if not page.is_file():
            log.error("dashboard not installed: %s is missing (set SHIFTCAL_FRONTEND_DIR)", page)
            raise HTTPException(404, "dashboard not installed (set SHIFTCAL_FRONTEND_DIR; the server log names "
                                     "the folder)")
        return FileResponse(page, media_type="text/html")

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly():
        path = plotly_js()
        if path is None:
            raise HTTPException(404, "plotly.min.js not found in the installed plotly package")
        return FileResponse(path, media_type="text/javascript",
                            headers={"Cache-Control": "public, max-age=86400"})

    app.mount("/static", StaticFiles(directory=folder, check_dir=False), name="static")


def _install_error_handlers(app: FastAPI) -> None:
    """JSON errors everywhere: store errors to their statuses, unexpected errors to a readable 500."""
    from calib_store import errors as E

    status_of = [
        (E.NotFound, 404), (E.AlreadyExists, 409), (E.Conflict, 409), (E.Frozen, 409),
        (E.ValidationFailed, 422), (E.ImportFailed, 422),
    ]

    async def store_error(_request: Request, exc: E.StoreError):
        for cls, status in status_of:
            if isinstance(exc, cls):
                return JSONResponse({"detail": exc.detail()}, status_code=status)
        return JSONResponse({"detail": exc.detail()}, status_code=400)

    app.add_exception_handler(E.StoreError, store_error)

    async def validation_error(_request: Request, exc: RequestValidationError):
        problems = []
        for err in exc.errors():
            loc = [str(p) for p in err.get("loc", ()) if p not in _LOC_NOISE]
            problems.append({"field": ".".join(loc), "message": err.get("msg", ""), "type": err.get("type")})
        if problems:
            first = problems[0]
            message = f"{first['field'] or 'request'}: {first['message']}"
            if len(problems) > 1:
                message += f" (and {len(problems) - 1} more problem(s))"
        else:
            message = "invalid request"
        # keep FastAPI's list under "errors" for clients that read it
        return JSONResponse({"detail": {"message": message, "problems": problems,
                                        "errors": _jsonable_errors(exc.errors())}}, status_code=422)

    app.add_exception_handler(RequestValidationError, validation_error)

    async def unexpected(request: Request, exc: Exception):
        # the answer names no path, message or stack: those go to the server log under a reference
        import secrets

        ref = secrets.token_hex(6)
        log.error("unhandled error [ref %s] in %s %s", ref, request.method, request.url.path, exc_info=exc)
        return JSONResponse({"detail": f"internal error (reference {ref}; the server log has the details)"},
                            status_code=500)

    app.add_exception_handler(Exception, unexpected)


_LOC_NOISE = {"body", "id", "custom", "constrained-str", "function-after[_monotonic(), list[float]]"}
"""Parts of pydantic error locations that are not field names (union tags)."""


def _jsonable_errors(errors) -> list:
    from fastapi.encoders import jsonable_encoder

    out = []
    for e in errors:
        e = dict(e)
        e.pop("ctx", None)
        e.pop("input", None)
        out.append(e)
    return jsonable_encoder(out)


def serve(host: str = "127.0.0.1", port: int = 8000, *, workers: int | None = None,
          log_level: str | None = None) -> None:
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
        raise SystemExit(f"shiftcal serve: with SHIFTCAL_AUTH=off the server listens only on 127.0.0.1 "
                         f"(single-user local use), not on {host!r}; turn sign-in on to serve other machines")
    if s.auth_on and not _is_loopback(host) and set(s.allowed_hosts) <= set(LOOPBACK_HOSTS):
        log.warning("listening on %s, but SHIFTCAL_ALLOWED_HOSTS only allows loopback names: set it to the "
                    "server's host name(s)", host)
    n = workers if workers is not None else s.workers
    uvicorn.run("backend.main:app", host=host, port=port, workers=n if n > 1 else None,
                log_level=log_level or s.log_level, access_log=False)


def _is_loopback(host: str) -> bool:
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


app = create_app()
