"""Static content: the dashboard folder, plotly.js from the plotly package, offline Swagger UI / ReDoc."""

from __future__ import annotations

import logging
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from backend.settings import Settings

log = logging.getLogger("shiftcal")


def frontend_dir(settings: Settings) -> Path:
    """The dashboard folder: ``SHIFTCAL_FRONTEND_DIR``, else the installed ``backend/frontend`` (wheel), else
    ``frontend/`` beside the package (source checkout, editable install), else ./frontend."""
    if settings.frontend_dir:
        return Path(settings.frontend_dir)
    import backend

    package = Path(backend.__file__).resolve().parent
    for folder in (package / "frontend", package.parent / "frontend"):
        if folder.is_dir():
            return folder
    return Path.cwd() / "frontend"


def plotly_js() -> Path | None:
    """``plotly.min.js`` shipped inside the plotly Python package (no CDN at run time)."""
    try:
        import plotly
    except ImportError:  # pragma: no cover - plotly is a dependency
        return None
    path = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"
    return path if path.is_file() else None


def offline_docs_dir() -> Path | None:
    """Swagger UI / ReDoc assets shipped by the ``fastapi-offline`` package (no CDN at run time)."""
    try:
        import fastapi_offline
    except ImportError:
        log.warning("fastapi-offline is not installed: /docs loads Swagger UI from a CDN")
        return None
    folder = Path(fastapi_offline.__file__).resolve().parent / "static"
    return folder if (folder / "swagger-ui-bundle.js").is_file() else None


def mount_offline_docs(app: FastAPI, folder: Path) -> None:
    from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html

    openapi_url = app.openapi_url
    if openapi_url is None:  # no schema served: nothing to document
        return
    app.mount("/vendor/docs", StaticFiles(directory=folder), name="vendor-docs")

    @app.get("/docs", include_in_schema=False)
    def swagger_ui():
        return get_swagger_ui_html(
            openapi_url=openapi_url,
            title="ShiftCal API",
            oauth2_redirect_url=app.swagger_ui_oauth2_redirect_url,
            swagger_js_url="/vendor/docs/swagger-ui-bundle.js",
            swagger_css_url="/vendor/docs/swagger-ui.css",
            swagger_favicon_url="/vendor/docs/favicon.png",
        )

    if app.swagger_ui_oauth2_redirect_url is not None:

        @app.get(app.swagger_ui_oauth2_redirect_url, include_in_schema=False)
        def swagger_ui_redirect():
            return get_swagger_ui_oauth2_redirect_html()

    @app.get("/redoc", include_in_schema=False)
    def redoc():
        return get_redoc_html(
            openapi_url=openapi_url,
            title="ShiftCal API",
            redoc_js_url="/vendor/docs/redoc.standalone.js",
            redoc_favicon_url="/vendor/docs/favicon.png",
            with_google_fonts=False,
        )


def mount_frontend(app: FastAPI, settings: Settings) -> None:
    folder = frontend_dir(settings)

    @app.get("/", include_in_schema=False)
    def index():
        page = folder / "index.html"
        if not page.is_file():
            log.error("dashboard not installed: %s is missing (set SHIFTCAL_FRONTEND_DIR)", page)
            return JSONResponse(
                {"detail": "dashboard not installed (set SHIFTCAL_FRONTEND_DIR; the server log names the folder)"},
                status_code=404,
            )
        return FileResponse(page, media_type="text/html")

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly():
        path = plotly_js()
        if path is None:
            return JSONResponse({"detail": "plotly.min.js not found in the installed plotly package"}, status_code=404)
        return FileResponse(path, media_type="text/javascript", headers={"Cache-Control": "public, max-age=86400"})

    app.mount("/static", StaticFiles(directory=folder, check_dir=False), name="static")
