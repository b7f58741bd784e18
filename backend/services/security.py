"""HTTP hardening and the audit trail of every change, as ASGI middleware, plus the upload check.

- :class:`SecurityHeaders`: a Content-Security-Policy allowing only the app's own scripts (no inline
  script; the API docs pages get the hashes of their own inline scripts), ``frame-ancestors 'none'``,
  ``X-Content-Type-Options: nosniff``, ``Referrer-Policy``, ``Cross-Origin-Opener-Policy``.
- :class:`OriginCheck`: a state-changing request (POST, PUT, PATCH, DELETE) whose ``Origin`` is not the
  server's own (nor in ``SHIFTCAL_ALLOWED_ORIGINS``), or that the browser marks ``Sec-Fetch-Site:
  cross-site``, is refused with 403 before it reaches a route.  The Host allow-list is Starlette's
  ``TrustedHostMiddleware`` with ``SHIFTCAL_ALLOWED_HOSTS`` (installed by ``backend.main``).
- :class:`AuditTrail`: every state-changing API request that succeeded, or was refused for lack of
  rights, is appended to the hash-chained audit log with the signed-in user, the operation, the path,
  the client address and the content hash of what was written.
"""

from __future__ import annotations

import base64
import hashlib
import json
import logging
import re
from dataclasses import dataclass, field

from starlette.concurrency import run_in_threadpool
from starlette.datastructures import Headers
from starlette.responses import JSONResponse

log = logging.getLogger("shiftcal.security")

UNSAFE_METHODS = {"POST", "PUT", "PATCH", "DELETE"}

CSP = (
    "default-src 'self'; script-src 'self'{extra}; style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; "
    "font-src 'self' data:; connect-src 'self'; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
    "form-action 'self'; frame-ancestors 'none'"
)
"""The policy; ``style-src`` allows inline styles because plotly.js sets them on its SVG elements (styles, not
scripts)."""

_INLINE_SCRIPT = re.compile(rb"<script(?![^>]*\bsrc=)[^>]*>(.*?)</script>", re.S | re.I)
_DOCS_PATHS = ("/docs", "/redoc")


def _csp_for(body: bytes | None) -> str:
    if body is None:
        return CSP.format(extra="")
    hashes = [base64.b64encode(hashlib.sha256(m.group(1)).digest()).decode() for m in _INLINE_SCRIPT.finditer(body)]
    return CSP.format(extra="".join(f" 'sha256-{h}'" for h in hashes))


class SecurityHeaders:
    """Security headers on every HTTP response."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        docs = scope.get("path") in _DOCS_PATHS
        held: list[dict] = []

        def _headers(message, body: bytes | None):
            headers = [
                (k, v)
                for k, v in message.get("headers", [])
                if k.lower() not in (b"content-security-policy", b"x-frame-options")
            ]
            headers += [
                (b"content-security-policy", _csp_for(body).encode()),
                (b"x-content-type-options", b"nosniff"),
                (b"x-frame-options", b"DENY"),
                (b"referrer-policy", b"same-origin"),
                (b"cross-origin-opener-policy", b"same-origin"),
                (b"permissions-policy", b"camera=(), microphone=(), geolocation=()"),
            ]
            if scope.get("path", "").startswith("/api/auth") and not any(
                k.lower() == b"cache-control" for k, _ in headers
            ):
                headers.append((b"cache-control", b"no-store"))
            return {**message, "headers": headers}

        async def send_with_headers(message):
            if not docs:
                if message["type"] == "http.response.start":
                    message = _headers(message, None)
                return await send(message)
            # the docs pages are small HTML: hold them to hash their inline scripts into the policy
            held.append(message)
            if message["type"] == "http.response.body" and not message.get("more_body"):
                body = b"".join(m.get("body", b"") for m in held if m["type"] == "http.response.body")
                start = next(m for m in held if m["type"] == "http.response.start")
                await send(_headers(start, body))
                await send({"type": "http.response.body", "body": body})

        await self.app(scope, receive, send_with_headers)


def _own_origins(scope, headers: Headers) -> set[str]:
    host = headers.get("host", "")
    scheme = scope.get("scheme", "http")
    out = {f"{scheme}://{host}"}
    if scheme == "http":
        out.add(f"https://{host}")  # behind a TLS-terminating proxy the browser's origin is https
    return out


class OriginCheck:
    """403 for a state-changing request from another origin (cross-site request forgery, DNS rebinding)."""

    def __init__(self, app, allowed_origins: list[str] | tuple[str, ...] = ()) -> None:
        self.app = app
        self.allowed = {o.rstrip("/") for o in allowed_origins}

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] not in UNSAFE_METHODS:
            return await self.app(scope, receive, send)
        headers = Headers(scope=scope)
        origin = headers.get("origin")
        refuse = None
        if origin is not None:
            if origin.rstrip("/") not in (_own_origins(scope, headers) | self.allowed):
                refuse = f"Origin {origin!r} may not change data on this server"
        elif headers.get("sec-fetch-site") == "cross-site":
            refuse = "a cross-site request may not change data on this server"
        if refuse:
            _audit_refusal(scope, headers, refuse)
            return await JSONResponse({"detail": refuse}, status_code=403)(scope, receive, send)
        return await self.app(scope, receive, send)


def _audit_refusal(scope, headers: Headers, reason: str) -> None:
    app = scope.get("app")
    engine = getattr(getattr(app, "state", None), "engine", None)
    if engine is None:
        return
    try:
        from sqlmodel import Session

        from calib_store import audit

        with Session(engine) as session:
            audit.append(
                session,
                actor="anonymous",
                action=f"{scope['method']} {scope['path']}",
                outcome="denied",
                target=scope["path"],
                client=(scope.get("client") or ("",))[0],
                details={"reason": reason, "origin": headers.get("origin")},
            )
    except Exception:  # noqa: BLE001 - the refusal stands even if it cannot be logged
        log.exception("could not audit a refused request")


# ---------------------------------------------------------------------------------------- audit trail

NO_BODY_HASH = {"login", "create_user", "update_user", "create_token"}
"""Operations whose request body holds a secret: its hash is not recorded."""
SELF_AUDITED = {"login", "oidc_callback", "oidc_login"}
"""Operations that write their own audit entries."""
_CAPTURE_LIMIT = 256 * 1024


def _content_hash(body: bytes, response_json) -> str:
    if isinstance(response_json, dict):
        for obj in (response_json, response_json.get("version")):
            if isinstance(obj, dict) and isinstance(obj.get("content_hash"), str):
                return obj["content_hash"]
    return hashlib.sha256(body).hexdigest() if body else ""


def _details(status: int, scope, response_json) -> dict:
    d: dict = {"status": status, "method": scope["method"]}
    if scope.get("query_string"):
        d["query"] = scope["query_string"].decode("latin-1")[:500]
    if isinstance(response_json, dict):
        version = response_json.get("version")
        obj: dict = version if isinstance(version, dict) else response_json
        for key in ("number", "id", "calibration", "name", "released", "role", "versions_deleted"):
            if key in obj and isinstance(obj[key], str | int | bool):
                d[key] = obj[key]
        if status >= 400:
            detail = response_json.get("detail")
            d["error"] = (
                detail
                if isinstance(detail, str)
                else (detail or {}).get("message", "")
                if isinstance(detail, dict)
                else ""
            )
    return d


@dataclass
class _Captured:
    """What the audit trail keeps of a response: its status and, when it is JSON, the start of its body."""

    status: int = 0
    json: bool = False
    body: bytearray = field(default_factory=bytearray)


class AuditTrail:
    """Appends every state-changing API request's outcome to the audit log (after the response)."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] not in UNSAFE_METHODS or not scope["path"].startswith("/api/"):
            return await self.app(scope, receive, send)
        body = bytearray()
        response = _Captured()

        async def recv():
            message = await receive()
            if message["type"] == "http.request" and len(body) < 50_000_000:
                body.extend(message.get("body", b""))
            return message

        async def snd(message):
            if message["type"] == "http.response.start":
                response.status = message["status"]
                ctype = Headers(raw=message.get("headers", [])).get("content-type", "")
                response.json = ctype.startswith("application/json")
            elif message["type"] == "http.response.body" and response.json and len(response.body) < _CAPTURE_LIMIT:
                response.body.extend(message.get("body", b""))
            await send(message)

        try:
            await self.app(scope, recv, snd)
        finally:
            await self._record(scope, bytes(body), response)

    async def _record(self, scope, body: bytes, response: _Captured) -> None:
        status = response.status
        route = scope.get("route")
        op = getattr(route, "operation_id", None) or f"{scope['method']} {scope['path']}"
        if op in SELF_AUDITED or not status:
            return
        if status < 400:
            outcome = "ok"
        elif status in (401, 403, 429):
            outcome = "denied"
        else:
            return  # a refused bad request changed nothing and said so to the caller
        state = scope.get("state") or {}
        principal = state.get("principal")
        engine = getattr(scope["app"].state, "engine", None)
        if engine is None:
            return
        try:
            rj = json.loads(bytes(response.body)) if response.body else None
        except ValueError:
            rj = None
        headers = Headers(scope=scope)
        entry = dict(
            actor=principal.name if principal else "anonymous",
            role=principal.role if principal else "",
            action=op,
            target=scope["path"],
            outcome=outcome,
            client=(scope.get("client") or ("",))[0],
            content_hash="" if op in NO_BODY_HASH else _content_hash(body, rj),
            details=_details(status, scope, rj)
            | ({"user_agent": headers.get("user-agent", "")[:120]} if outcome == "denied" else {}),
        )

        def write():
            from sqlmodel import Session

            from calib_store import audit

            with Session(engine) as session:
                audit.append(session, **entry)

        try:
            await run_in_threadpool(write)
        except Exception:  # noqa: BLE001 - never turn a done change into an error answer
            log.exception("could not write the audit entry for %s %s", scope["method"], scope["path"])


# ------------------------------------------------------------------------------------------- uploads

UPLOAD_SUFFIXES = {".dcm": "dcm", ".cdfx": "cdfx", ".cdf": "cdfx", ".xml": "cdfx", ".json": "json"}


def check_upload(filename: str, content: bytes, limit_bytes: int) -> None:
    """Refuse an upload before any parser sees it: size, file type by name, and content that fits the type.

    Raises ``TooLarge`` (413), ``UnsupportedType`` (415) or ``InvalidRequest`` (422: empty, binary, or content
    that is not what the name says), each naming the file.
    """
    from backend.services.errors import InvalidRequest, UnsupportedType
    from calib_store.errors import TooLarge

    name = filename or "upload"
    if len(content) > limit_bytes:
        raise TooLarge(f"file: {name} is larger than the upload limit of {limit_bytes} bytes")
    suffix = "." + name.rsplit(".", 1)[-1].lower() if "." in name else ""
    kind = UPLOAD_SUFFIXES.get(suffix)
    if kind is None:
        raise UnsupportedType(f"file: {name}: only {', '.join(sorted(UPLOAD_SUFFIXES))} files can be imported")
    if not content.strip():
        raise InvalidRequest(f"file: {name} is empty")
    if b"\x00" in content[:65536]:
        raise InvalidRequest(f"file: {name} is binary, not a {kind.upper()} text file")
    head = content[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")
    if kind == "cdfx" and not head.startswith(b"<"):
        raise InvalidRequest(f"file: {name} is not XML (a CDFX file starts with '<')")
    if kind == "json" and not head.startswith((b"{", b"[")):
        raise InvalidRequest(f"file: {name} is not JSON (it must start with '{{')")
