"""``/api/calibrations``: versioned calibration datasets, diffs, history, export and import.

Thin handlers over :mod:`calib_store.store`; store errors become JSON errors here (so the router behaves
the same with or without the application's global handlers):

==========================  ======  ==========================================================
store error                 status  body ``detail``
==========================  ======  ==========================================================
NotFound                    404     message
AlreadyExists, Frozen       409     message
Conflict (stale base)       409     ``{message, head_version, diff}``
ValidationFailed            422     ``{message, problems: [{parameter, cell, axis, message}]}``
ImportFailed                422     ``{message, problems}``
upload over the limit       413     message
==========================  ======  ==========================================================

The router is mounted under ``/api`` by ``backend.main`` (``prefix="/calibrations"`` here).
"""

from __future__ import annotations

from collections.abc import Callable
from enum import StrEnum
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, HTTPException, Query, Request, UploadFile
from fastapi import Path as PathParam
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field

from backend.api.deps import SessionDep
from backend.services.auth import Actor
from backend.services.security import check_upload
from calib_store import store
from calib_store.diff import Diff
from calib_store.errors import (
    AlreadyExists,
    Conflict,
    Frozen,
    ImportFailed,
    NotFound,
    StoreError,
    ValidationFailed,
)
from calib_store.formats.common import ImportReport
from calib_store.info import CalibrationInfo, HistoryEntry, VersionInfo
from calib_store.model import Dataset, FuzzySystem

router = APIRouter(prefix="/calibrations", tags=["calibrations"])

_STATUS: list[tuple[type[StoreError], int]] = [
    (NotFound, 404),
    (AlreadyExists, 409),
    (Conflict, 409),
    (Frozen, 409),
    (ValidationFailed, 422),
    (ImportFailed, 422),
]


def _http(exc: StoreError) -> HTTPException:
    for cls, code in _STATUS:
        if isinstance(exc, cls):
            return HTTPException(status_code=code, detail=exc.detail())
    return HTTPException(status_code=400, detail=exc.detail())


def _call(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Run a store function, turning store errors into HTTP errors."""
    try:
        return fn(*args, **kwargs)
    except StoreError as exc:
        raise _http(exc) from exc


def _derive_hook() -> Callable[[Dataset], Dataset]:
    """The fuzzy compiler (``backend.tcu.fuzzy.with_compiled_offset_map``), imported when first needed."""
    from backend.tcu.fuzzy import with_compiled_offset_map

    return with_compiled_offset_map


def _upload_limit(request: Request) -> int:
    settings = getattr(request.app.state, "settings", None)
    if settings is None:
        from backend.settings import get_settings

        settings = get_settings()
    return int(settings.max_upload_bytes)


# ----------------------------------------------------------------------------------------------- schemas


_AUTHOR_IGNORED = "ignored: the signed-in user is recorded as the author"


class CreateCalibration(BaseModel):
    """Body of ``POST /api/calibrations``: a new calibration copied from another one."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "name": "heavy-truck",
                    "description": "22 t tractor, mountain routes",
                    "from_calibration": "paper-default",
                    "message": "start from the paper's calibration",
                }
            ]
        },
    )

    name: str = Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
    description: str = ""
    from_calibration: str = "paper-default"
    from_version: int | None = Field(None, ge=1, le=2**31 - 1, description="source version (default: its head)")
    author: str | None = Field(None, max_length=200, deprecated=True, description=_AUTHOR_IGNORED)
    message: str = ""


class CreateVersion(BaseModel):
    """Body of ``POST /api/calibrations/{name}/versions``.

    ``changes`` maps a parameter name to the fields to replace (``values``, ``x``, ``y``, ``unit``,
    ``min``, ``max``, ``description``...), to a whole new parameter (with ``kind`` and ``values``), or to
    ``null`` / ``{"remove": true}`` to remove it.  The compiled offset map ``FZY_OffsetMap`` is derived: it
    is recomputed by the server when ``fuzzy`` changes and cannot be edited directly.
    """

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "base_version": 1,
                    "message": "later 1→2 upshift at full pedal",
                    "changes": {"SHFT_Up12_kmh": {"values": [10.0, 12.0, 15.0, 18.0, 21.0, 24.0]}},
                }
            ]
        },
    )

    base_version: int = Field(ge=1, le=2**31 - 1, description="the version the edit started from; must be the head")
    author: str | None = Field(None, max_length=200, deprecated=True, description=_AUTHOR_IGNORED)
    message: str = ""
    changes: dict[str, dict[str, Any] | None] = Field(default_factory=dict)
    fuzzy: FuzzySystem | None = None


class VersionDetail(VersionInfo):
    """A version with its complete dataset."""

    dataset: Dataset


class ImportResult(BaseModel):
    """Answer of an import: the new version and what was imported, added, skipped."""

    version: VersionInfo
    report: ImportReport


class ExportFormat(StrEnum):
    dcm = "dcm"
    cdfx = "cdfx"
    csv = "csv"
    json = "json"
    h = "h"


Name = Annotated[str, PathParam(max_length=128, examples=["paper-default"], description="calibration name")]
MAX_VERSION = 2**31 - 1
Number = Annotated[int, PathParam(ge=1, le=MAX_VERSION, examples=[1], description="version number")]


def _err(description: str, example: Any) -> dict[str, Any]:
    return {"description": description, "content": {"application/json": {"example": {"detail": example}}}}


_404 = {404: _err("unknown calibration or version", "calibration 'x' not found")}
_409_STALE = {
    409: _err(
        "stale base version (someone else wrote first): nothing written",
        {
            "message": "version 1 is not the head of 'paper-default' (head is 2): reload, merge the diff and retry",
            "head_version": 2,
            "diff": {
                "from_version": 1,
                "to_version": 2,
                "changed": [
                    {
                        "parameter": "SHFT_Up12_kmh",
                        "fields": ["values"],
                        "cells": [{"cell": [5], "old": 31.0, "new": 29.0}],
                        "axis_changes": [],
                        "meta": {},
                    }
                ],
                "added": [],
                "removed": [],
                "fuzzy_changed": False,
            },
        },
    )
}
_422_PROBLEMS = {
    422: _err(
        "implausible calibration data: every problem, nothing written",
        {
            "message": "1 plausibility problem(s); nothing was written",
            "problems": [
                {
                    "parameter": "SHFT_Dn21_kmh",
                    "cell": [2],
                    "axis": None,
                    "message": "the 2→1 downshift line must lie below the 1→2 upshift line: at pedal 40.0 % "
                    "SHFT_Dn21_kmh = 25.0 is not below SHFT_Up12_kmh = 19.0",
                }
            ],
        },
    )
}


# ------------------------------------------------------------------------------------------------ routes


@router.get("", operation_id="list_calibrations", response_model=list[CalibrationInfo], summary="List calibrations")
def list_calibrations(session: SessionDep):
    """Every calibration with its head, released reference version and last change."""
    return _call(store.list_calibrations, session)


@router.post(
    "",
    operation_id="create_calibration",
    response_model=CalibrationInfo,
    status_code=201,
    summary="Create a calibration as a copy of another",
    responses={**_404, 409: _err("the name exists", "calibration 'heavy-truck' already exists"), **_422_PROBLEMS},
)
def create_calibration(body: CreateCalibration, session: SessionDep, actor: Actor):
    """A new calibration whose version 1 copies ``from_calibration`` (default ``paper-default``) at
    ``from_version`` (default its head)."""
    return _call(
        store.create_calibration,
        session,
        body.name,
        author=actor.name,
        message=body.message,
        description=body.description,
        from_calibration=body.from_calibration,
        from_version=body.from_version,
    )


@router.get(
    "/{name}", operation_id="get_calibration", response_model=CalibrationInfo, summary="One calibration", responses=_404
)
def get_calibration(name: Name, session: SessionDep):
    """The calibration with ``parameter_count`` of its head version."""
    return _call(store.get_calibration, session, name)


@router.get(
    "/{name}/versions",
    operation_id="list_versions",
    response_model=list[VersionInfo],
    summary="Versions of a calibration",
    responses=_404,
)
def list_versions(
    name: Name,
    session: SessionDep,
    limit: Annotated[int | None, Query(ge=1, le=100_000)] = None,
    offset: Annotated[int, Query(ge=0, le=MAX_VERSION)] = 0,
    newest_first: bool = False,
):
    """Versions 1..N (oldest first unless ``newest_first``); ``limit``/``offset`` page through them."""
    return _call(store.list_versions, session, name, limit=limit, offset=offset, newest_first=newest_first)


@router.get(
    "/{name}/versions/{n}",
    operation_id="get_version",
    response_model=VersionDetail,
    summary="One version with its dataset",
    responses=_404,
)
def get_version(name: Name, n: Number, session: SessionDep):
    """Version ``n`` with its complete dataset (parameters and fuzzy system)."""
    info, ds = _call(store.get_version, session, name, n)
    return VersionDetail(**info.model_dump(), dataset=ds)


@router.post(
    "/{name}/versions",
    operation_id="create_version",
    response_model=VersionInfo,
    status_code=201,
    summary="Make a new version from the head plus changes",
    responses={**_404, **_409_STALE, **_422_PROBLEMS},
)
def create_version(name: Name, body: CreateVersion, session: SessionDep, actor: Actor):
    """Version head+1 = ``base_version`` + ``changes`` (+ ``fuzzy``).  Refused with 409 and the diff when
    ``base_version`` is not the head, with 422 and every plausibility problem otherwise; nothing is written
    in either case."""
    return _call(
        store.create_version,
        session,
        name,
        base_version=body.base_version,
        author=actor.name,
        message=body.message,
        changes=body.changes,
        fuzzy=body.fuzzy,
        derive=_derive_hook(),
    )


@router.post(
    "/{name}/versions/{n}/release",
    operation_id="release_version",
    response_model=VersionInfo,
    summary="Release (freeze) a version as the reference",
    responses=_404,
)
def release_version(name: Name, n: Number, session: SessionDep, actor: Actor):
    """Freeze version ``n``: it can no longer be changed or deleted and becomes the reference version
    (INCA's reference page); the signed-in releaser is recorded.  Releasing twice is fine (the first
    release stands)."""
    return _call(store.release_version, session, name, n, author=actor.name)


@router.get(
    "/{name}/diff",
    operation_id="diff_versions",
    response_model=Diff,
    summary="Difference between two versions",
    responses=_404,
)
def diff_versions(
    name: Name,
    session: SessionDep,
    from_: Annotated[int, Query(alias="from", ge=1, le=MAX_VERSION, examples=[1])],
    to: Annotated[int, Query(ge=1, le=MAX_VERSION, examples=[2])],
):
    """Per parameter and per cell (old, new), axis changes, added and removed parameters, and whether the
    fuzzy system changed, from version ``from`` to version ``to``."""
    return _call(store.diff_versions, session, name, from_, to)


@router.get(
    "/{name}/parameters/{param}/history",
    operation_id="parameter_history",
    response_model=list[HistoryEntry],
    summary="Which versions changed a parameter",
    responses={
        404: _err(
            "unknown calibration, or the parameter never existed",
            "calibration 'paper-default' never had a parameter 'X'",
        )
    },
)
def parameter_history(
    name: Name, param: Annotated[str, PathParam(max_length=200, examples=["SHFT_Up12_kmh"])], session: SessionDep
):
    """Every version that added, changed or removed ``param``: who, when, why.  ``@fuzzy`` is the fuzzy
    system."""
    return _call(store.parameter_history, session, name, param)


@router.get(
    "/{name}/versions/{n}/export",
    operation_id="export_version",
    summary="Export a version as a file",
    response_class=Response,
    responses={
        **_404,
        200: {
            "description": "the file (attachment)",
            "content": {
                "text/plain": {},
                "application/xml": {},
                "text/csv": {},
                "application/json": {},
                "text/x-c": {},
            },
        },
    },
)
def export_version(
    name: Name,
    n: Number,
    session: SessionDep,
    format: Annotated[
        ExportFormat,
        Query(description="dcm (DCM 2.0), cdfx (ASAM CDF 2.0), csv (long form), json (lossless), h (C header)"),
    ] = ExportFormat.dcm,
):
    """Version ``n`` as DCM, CDFX (with the version chain's history), CSV, JSON or C header; download
    named ``{name}_v{n}.{ext}``."""
    content, media_type, filename = _call(store.export_version, session, name, n, format.value)
    return Response(
        content=content, media_type=media_type, headers={"Content-Disposition": f'attachment; filename="{filename}"'}
    )


@router.post(
    "/{name}/import",
    operation_id="import_calibration",
    response_model=ImportResult,
    status_code=201,
    summary="Import a DCM, CDFX or JSON file as a new version",
    responses={
        **_404,
        **_409_STALE,
        413: _err("file larger than the upload limit", "upload of 6000000 bytes exceeds the limit of 5000000 bytes"),
        422: _err(
            "unparsable or implausible file",
            {
                "message": "cannot read the DCM file: line 1: not a DCM file: KONSERVIERUNG_FORMAT 2.0 must come first",
                "problems": [],
            },
        ),
    },
)
def import_calibration(
    name: Name,
    request: Request,
    session: SessionDep,
    file: Annotated[UploadFile, File(description="DCM (.dcm), CDFX (.cdfx) or JSON (.json) file")],
    actor: Actor,
    author: Annotated[str | None, Form(max_length=200, deprecated=True, description=_AUTHOR_IGNORED)] = None,
    message: Annotated[str, Form()] = "",
    base_version: Annotated[int | None, Form(ge=1, le=MAX_VERSION)] = None,
):
    """The file's parameters become changes onto ``base_version`` (default head): parameters the base has
    are replaced, new ones are added (``report.added``), nothing is removed; blocks the model cannot hold
    are listed in ``report.skipped`` with the reason."""
    limit = _upload_limit(request)
    content = file.file.read(limit + 1)
    if len(content) > limit:
        raise HTTPException(413, detail=f"upload of more than {limit} bytes exceeds the limit of {limit} bytes")
    check_upload(file.filename or "upload", content, limit)
    info, report = _call(
        store.import_file,
        session,
        name,
        file.filename or "upload",
        content,
        author=actor.name,
        message=message,
        base_version=base_version,
        derive=_derive_hook(),
    )
    return ImportResult(version=info, report=report)
