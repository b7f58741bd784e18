"""The one table from domain errors to HTTP statuses, the error handlers, and the error schema of the API.

Services and the store raise domain errors (:mod:`calib_store.errors`, :mod:`backend.services.errors`);
routers let them through (they neither catch them nor raise ``HTTPException``: tests/test_architecture.py);
only this module turns them into HTTP answers.  Every error answer is JSON
``{"detail": ...}``: a readable message, or ``{message, problems, ...}`` (:class:`ErrorBody`).

=====================================  ======  ======================================================
error                                  status  body ``detail``
=====================================  ======  ======================================================
services BadRequest                    400     message
services Unauthenticated               401     message, with ``WWW-Authenticate``
services Forbidden                     403     message
calib_store SelfRelease (four-eyes)    403     message
calib_store NotFound                   404     message
services UnknownResource               404     message
calib_store AlreadyExists, Frozen      409     message
calib_store Conflict (stale base)      409     ``{message, head_version, diff}``
services Conflicting                   409     message
calib_store TooLarge                   413     message
services UnsupportedType               415     message
calib_store ValidationFailed/NoChange  422     ``{message, problems: [{parameter, cell, axis, message}]}``
calib_store ImportFailed               422     ``{message, problems}``
calib_store InvalidAccount             422     message
services InvalidRequest                422     message
request validation (FastAPI)           422     ``{message, problems: [{field, message, type}], errors}``
services TooManyRequests               429     message, with ``Retry-After``
services UpstreamFailed                502     message
calib_store Busy, services Unavailable 503     message, with ``Retry-After`` (a full simulation queue:
                                               1 s, a full sweep queue: 5 s)
anything else                          500     ``internal error (reference <ref>; ...)``: no type,
                                               path, SQL or traceback (the server log has them)
=====================================  ======  ======================================================
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from backend.services import errors as S
from calib_store import errors as E

log = logging.getLogger("shiftcal")

STATUS_OF: list[tuple[type[Exception], int]] = [
    (S.BadRequest, 400),
    (S.Unauthenticated, 401),
    (S.Forbidden, 403),
    (E.SelfRelease, 403),
    (E.NotFound, 404),
    (S.UnknownResource, 404),
    (E.AlreadyExists, 409),
    (E.Conflict, 409),
    (E.Frozen, 409),
    (S.Conflicting, 409),
    (E.TooLarge, 413),
    (S.UnsupportedType, 415),
    (E.ValidationFailed, 422),
    (E.ImportFailed, 422),
    (E.InvalidAccount, 422),
    (S.InvalidRequest, 422),
    (S.TooManyRequests, 429),
    (S.UpstreamFailed, 502),
    (E.Busy, 503),
    (S.Unavailable, 503),
]
"""Domain error → HTTP status (first match wins; subclasses before their bases where it matters)."""


def status_of(exc: Exception) -> int:
    for cls, status in STATUS_OF:
        if isinstance(exc, cls):
            return status
    return 400


class ErrorInfo(BaseModel):
    """A structured error: a message and, where there are several, the problems (field or parameter, cell)."""

    model_config = ConfigDict(extra="allow")

    message: str
    problems: list[dict[str, Any]] = Field(default_factory=list)


class ErrorBody(BaseModel):
    """Body of every error answer."""

    detail: str | ErrorInfo


def _answer(exc: E.StoreError | S.ServiceError) -> JSONResponse:
    status = status_of(exc)
    headers = None
    if status in (429, 503):
        headers = {"Retry-After": str(getattr(exc, "retry_after_s", 1))}
    elif status == 401:
        headers = {"WWW-Authenticate": 'Bearer realm="shiftcal"'}
    return JSONResponse({"detail": exc.detail()}, status_code=status, headers=headers)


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


def install_error_handlers(app: FastAPI) -> None:
    """JSON errors everywhere: domain errors by :data:`STATUS_OF`, unexpected errors to a readable 500."""

    async def domain_error(_request: Request, exc: Exception):
        return _answer(exc)  # type: ignore[arg-type]

    app.add_exception_handler(E.StoreError, domain_error)
    app.add_exception_handler(S.ServiceError, domain_error)

    @app.exception_handler(RequestValidationError)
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
        return JSONResponse(
            {"detail": {"message": message, "problems": problems, "errors": _jsonable_errors(exc.errors())}},
            status_code=422,
        )

    async def unexpected(request: Request, exc: Exception):
        import secrets

        from calib_store.rows import is_lock_error

        if is_lock_error(exc):  # a writer outlasted every retry: back-pressure, not a server fault
            return _answer(E.Busy("the database is busy with other writers; retry shortly"))
        # the answer names no path, message or stack: those go to the server log under a reference
        ref = secrets.token_hex(6)
        log.error("unhandled error [ref %s] in %s %s", ref, request.method, request.url.path, exc_info=exc)
        return JSONResponse(
            {"detail": f"internal error (reference {ref}; the server log has the details)"}, status_code=500
        )

    app.add_exception_handler(Exception, unexpected)


def _ref(name: str) -> dict:
    return {"$ref": f"#/components/schemas/{name}"}


def document_errors(app: FastAPI) -> None:
    """Make the OpenAPI schema state the error answers the server gives (wraps ``app.openapi``).

    Every operation documents 422 (and, with a body, 400 "not JSON" and 413 "too large"; unless public,
    401 "sign in" and 403 "not allowed") with
    :class:`ErrorBody`; the 4xx answers the routes declare get the same schema.
    """
    from backend.services.auth import PUBLIC, ROUTE_ROLES

    original = app.openapi

    def openapi() -> dict:
        if app.openapi_schema:
            return app.openapi_schema
        spec = original()
        schemas = spec.setdefault("components", {}).setdefault("schemas", {})
        defs = ErrorBody.model_json_schema(ref_template="#/components/schemas/{model}")
        for name, sub in defs.pop("$defs", {}).items():
            schemas[name] = sub
        schemas["ErrorBody"] = defs
        schemas.pop("HTTPValidationError", None)
        schemas.pop("ValidationError", None)
        for path in spec.get("paths", {}).values():
            for op in path.values():
                if not isinstance(op, dict) or "responses" not in op:
                    continue
                responses = op["responses"]
                extra = {"422": "invalid request: every problem, naming the field"}
                if ROUTE_ROLES.get(op.get("operationId", "")) != PUBLIC:
                    extra |= {
                        "401": "sign in first (session cookie or `Authorization: Bearer` token)",
                        "403": "the signed-in role or a policy (read-only calibration, four-eyes release, "
                        "CSRF check) does not allow it",
                    }
                if "requestBody" in op:
                    extra |= {
                        "400": "the body cannot be parsed (a broken multipart form)",
                        "413": "the body exceeds the size limit",
                    }
                for code, text in extra.items():
                    responses.setdefault(code, {"description": text})
                for code, resp in responses.items():
                    if code.startswith(("4", "5")):
                        content = resp.setdefault("content", {}).setdefault("application/json", {})
                        content["schema"] = _ref("ErrorBody")
        app.openapi_schema = spec
        return spec

    app.openapi = openapi  # type: ignore[method-assign]
