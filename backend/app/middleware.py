"""ASGI middleware of the application: the request body limit, and OPTIONS answered for every route."""

from __future__ import annotations

from fastapi.responses import JSONResponse, Response
from starlette.routing import compile_path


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
        return JSONResponse({"detail": f"{told} exceeds the limit of {self.max_body_size} bytes"}, status_code=413)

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


class Options:
    """``OPTIONS`` on any API path: 204 with ``Allow`` listing every method the path accepts.

    (Starlette would answer 405 naming one method.)  The methods come from the application's OpenAPI
    paths, so they are exactly what the schema documents.  Other requests pass through untouched.
    """

    def __init__(self, app, api) -> None:
        self.app = app
        self.api = api
        self._table: list[tuple] | None = None

    def _methods(self, path: str) -> set[str]:
        if self._table is None:
            table = []
            for template, ops in self.api.openapi().get("paths", {}).items():
                regex, _, _ = compile_path(template)
                table.append((regex, {m.upper() for m in ops if m in _HTTP_METHODS}))
            self._table = table
        out: set[str] = set()
        for regex, methods in self._table:
            if regex.match(path):
                out |= methods
        return out

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope.get("method") != "OPTIONS":
            return await self.app(scope, receive, send)
        methods = self._methods(scope["path"])
        if not methods:
            return await self.app(scope, receive, send)
        allow = ", ".join(sorted(methods | {"OPTIONS"}))
        return await Response(status_code=204, headers={"Allow": allow})(scope, receive, send)


_HTTP_METHODS = {"get", "put", "post", "delete", "patch", "head"}
