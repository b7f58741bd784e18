"""``/api/calibrations``: versioned calibration datasets, diffs, history, export and import.

Thin handlers over :mod:`calib_store.store`: they translate the request into a store call and return its
result.  Store errors pass through to the application, which maps them to statuses in one table
(:mod:`backend.app.errors`).  A value edit (``POST .../versions``, imports) cannot change a parameter's
definition (kind, units, limits): that is ``PUT .../parameters/{param}/definition``, an operation of its own.

The router is mounted under ``/api`` by ``backend.main`` (``prefix="/calibrations"`` here).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, Query, Request, UploadFile
from fastapi import Path as PathParam
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field

from backend.api.deps import SessionDep
from backend.services.calibrations import edit_options
from calib_store import store
from calib_store.diff import Diff
from calib_store.errors import TooLarge
from calib_store.formats.common import ImportReport
from calib_store.info import CalibrationInfo, HistoryEntry, VersionInfo
from calib_store.model import Dataset, FuzzySet, FuzzySystem, FuzzyVariable, ParameterKind
from calib_store.validation import (
    MAX_FUZZY_INPUT_SETS,
    MAX_FUZZY_OUTPUT_SETS,
    MAX_NAME_LENGTH,
    TEXT_LIMITS,
)

router = APIRouter(prefix="/calibrations", tags=["calibrations"])


def _settings(request: Request):
    settings = getattr(request.app.state, "settings", None)
    if settings is None:
        from backend.settings import get_settings

        settings = get_settings()
    return settings


def _upload_limit(request: Request) -> int:
    return int(_settings(request).max_upload_bytes)


def _options(request: Request) -> dict:
    """derive hook, required parameters and size limits of this server for a store write."""
    s = _settings(request)
    return edit_options(store.Limits(max_parameters=s.max_parameters, max_cells=s.max_cells))


_SINGLE_LINE = r"^[^\x00-\x08\x0a-\x1f\x7f-\x9f\u2028\u2029]*$"
_MULTI_LINE = r"^[^\x00-\x08\x0b-\x1f\x7f-\x9f\u2028\u2029]*$"
Author = Annotated[str, Field(min_length=1, max_length=TEXT_LIMITS["author"], pattern=_SINGLE_LINE)]
Message = Annotated[str, Field(max_length=TEXT_LIMITS["message"], pattern=_MULTI_LINE,
                               description="why (line feeds allowed, no other control characters)")]
ParamName = Annotated[str, Field(min_length=1, max_length=MAX_NAME_LENGTH, pattern=r"^[A-Za-z_][A-Za-z0-9_.]*$")]


def _strict_names(schema: dict) -> None:
    """Parameter names as keys: only identifiers (``patternProperties`` alone would allow any key)."""
    schema["additionalProperties"] = False
    schema.setdefault("propertyNames", {})["pattern"] = r"^[A-Za-z_][A-Za-z0-9_.]*$"


Number = float
Values = float | list[float] | list[list[float]]


class ParameterChange(BaseModel):
    """The fields of one parameter to set (an existing parameter: only the given ones change; a new one:
    ``kind`` and ``values`` at least), or ``{"remove": true}``.  ``kind``, ``unit``, ``unit_x``, ``unit_y``,
    ``min`` and ``max`` of an existing parameter are its definition: a value edit must leave them as they
    are (see ``PUT .../parameters/{param}/definition``)."""

    model_config = ConfigDict(extra="forbid")

    remove: bool | None = None
    name: ParamName | None = None
    kind: ParameterKind | None = None
    description: Annotated[str, Field(max_length=TEXT_LIMITS["description"], pattern=_MULTI_LINE)] | None = None
    group: Annotated[str, Field(max_length=TEXT_LIMITS["group"], pattern=_SINGLE_LINE)] | None = None
    unit: Annotated[str, Field(max_length=TEXT_LIMITS["unit"], pattern=_SINGLE_LINE)] | None = None
    unit_x: Annotated[str, Field(max_length=TEXT_LIMITS["unit_x"], pattern=_SINGLE_LINE)] | None = None
    unit_y: Annotated[str, Field(max_length=TEXT_LIMITS["unit_y"], pattern=_SINGLE_LINE)] | None = None
    x_label: Annotated[str, Field(max_length=TEXT_LIMITS["x_label"], pattern=_SINGLE_LINE)] | None = None
    y_label: Annotated[str, Field(max_length=TEXT_LIMITS["y_label"], pattern=_SINGLE_LINE)] | None = None
    x: list[float] | None = None
    y: list[float] | None = None
    values: Values | None = None
    min: float | None = None
    max: float | None = None
    derived: bool | None = None

    def fields(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.model_fields_set}


class FuzzyInput(FuzzyVariable):
    sets: list[FuzzySet] = Field(min_length=1, max_length=MAX_FUZZY_INPUT_SETS)


class FuzzyOutput(FuzzyVariable):
    sets: list[FuzzySet] = Field(min_length=1, max_length=MAX_FUZZY_OUTPUT_SETS)


class FuzzySystemEdit(FuzzySystem):
    """A fuzzy system as posted: bounded (sets per input and output, rule table), so that compiling its
    offset map stays within seconds; ``output_resolution`` must also be at least 1/1000 of the offset
    universe (checked with the other plausibility rules)."""

    mass: FuzzyInput
    grade: FuzzyInput
    offset: FuzzyOutput
    rules: list[list[str]] = Field(min_length=1, max_length=MAX_FUZZY_INPUT_SETS)

    def plain(self) -> FuzzySystem:
        return FuzzySystem.model_validate(self.model_dump())


# ----------------------------------------------------------------------------------------------- schemas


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
                    "author": "j.doe",
                    "message": "start from the paper's calibration",
                }
            ]
        },
    )

    name: str = Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
    description: Annotated[str, Field(max_length=TEXT_LIMITS["description"], pattern=_MULTI_LINE)] = ""
    from_calibration: str = Field("paper-default", max_length=128)
    from_version: int | None = Field(None, ge=1, le=2**31 - 1, description="source version (default: its head)")
    author: Author
    message: Message = ""


class CreateVersion(BaseModel):
    """Body of ``POST /api/calibrations/{name}/versions``.

    ``changes`` maps a parameter name to the fields to replace (``values``, ``x``, ``y``, ``description``,
    ``group``, labels), to a whole new parameter (with ``kind`` and ``values``), or to ``null`` /
    ``{"remove": true}`` to remove it.  An existing parameter's definition (``kind``, ``unit``, ``unit_x``,
    ``unit_y``, ``min``, ``max``) cannot change here (422 naming it; see the definition operation), the
    parameters the TCU needs cannot be removed, and an edit that changes nothing is a 422.  The compiled
    offset map ``FZY_OffsetMap`` is derived: it is recomputed by the server when ``fuzzy`` changes and
    cannot be edited directly.
    """

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "base_version": 1,
                    "author": "j.doe",
                    "message": "later 1→2 upshift at full pedal",
                    "changes": {"SHFT_Up12_kmh": {"values": [10.0, 12.0, 15.0, 18.0, 21.0, 24.0]}},
                }
            ]
        },
    )

    base_version: int = Field(ge=1, le=2**31 - 1, description="the version the edit started from; must be the head")
    author: Author
    message: Message = ""
    changes: dict[ParamName, ParameterChange | None] = Field(default_factory=dict, max_length=20_000,
                                                             json_schema_extra=_strict_names)

    def change_fields(self) -> dict[str, dict[str, Any] | None]:
        return {k: (v.fields() if v is not None else None) for k, v in self.changes.items()}
    fuzzy: FuzzySystemEdit | None = None


class DefinitionChange(BaseModel):
    """Body of ``PUT /api/calibrations/{name}/parameters/{param}/definition``: the new definition.

    Only the fields given change (``null`` clears a limit).  ``values``, ``x`` and ``y`` may come along
    where the new kind or limits need them.  ``message`` (the reason) is required.
    """

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"base_version": 1, "author": "j.doe", "message": "actuator spec sheet rev. C",
         "min": 100.0, "max": 5000.0}]})

    base_version: int = Field(ge=1, le=2**31 - 1, description="the version the change started from; the head")
    author: Author
    message: Annotated[str, Field(min_length=1, max_length=TEXT_LIMITS["message"], pattern=_MULTI_LINE)]
    kind: ParameterKind | None = None
    unit: Annotated[str, Field(max_length=TEXT_LIMITS["unit"], pattern=_SINGLE_LINE)] | None = None
    unit_x: Annotated[str, Field(max_length=TEXT_LIMITS["unit_x"], pattern=_SINGLE_LINE)] | None = None
    unit_y: Annotated[str, Field(max_length=TEXT_LIMITS["unit_y"], pattern=_SINGLE_LINE)] | None = None
    min: float | None = Field(None, allow_inf_nan=False)
    max: float | None = Field(None, allow_inf_nan=False)
    values: float | list[float] | list[list[float]] | None = None
    x: list[float] | None = None
    y: list[float] | None = None

    def fields(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.model_fields_set
                if k not in ("base_version", "author", "message")}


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
    return store.list_calibrations(session)


@router.post(
    "",
    operation_id="create_calibration",
    response_model=CalibrationInfo,
    status_code=201,
    summary="Create a calibration as a copy of another",
    responses={**_404, 409: _err("the name exists", "calibration 'heavy-truck' already exists"), **_422_PROBLEMS},
)
def create_calibration(body: CreateCalibration, request: Request, session: SessionDep):
    """A new calibration whose version 1 copies ``from_calibration`` (default ``paper-default``) at
    ``from_version`` (default its head)."""
    return store.create_calibration(
        session,
        body.name,
        author=body.author,
        message=body.message,
        description=body.description,
        from_calibration=body.from_calibration,
        from_version=body.from_version,
        limits=_options(request)["limits"],
    )


@router.get(
    "/{name}", operation_id="get_calibration", response_model=CalibrationInfo, summary="One calibration", responses=_404
)
def get_calibration(name: Name, session: SessionDep):
    """The calibration with ``parameter_count`` of its head version."""
    return store.get_calibration(session, name)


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
    return store.list_versions(session, name, limit=limit, offset=offset, newest_first=newest_first)


@router.get(
    "/{name}/versions/{n}",
    operation_id="get_version",
    response_model=VersionDetail,
    summary="One version with its dataset",
    responses=_404,
)
def get_version(name: Name, n: Number, session: SessionDep):
    """Version ``n`` with its complete dataset (parameters and fuzzy system)."""
    info, ds = store.get_version(session, name, n)
    return VersionDetail(**info.model_dump(), dataset=ds)


@router.post(
    "/{name}/versions",
    operation_id="create_version",
    response_model=VersionInfo,
    status_code=201,
    summary="Make a new version from the head plus changes",
    responses={**_404, **_409_STALE, **_422_PROBLEMS},
)
def create_version(name: Name, body: CreateVersion, request: Request, session: SessionDep):
    """Version head+1 = ``base_version`` + ``changes`` (+ ``fuzzy``).  Refused with 409 and the diff when
    ``base_version`` is not the head (also when it moved while the server was compiling the fuzzy system),
    with 422 and every problem otherwise; nothing is written in either case."""
    return store.create_version(
        session,
        name,
        base_version=body.base_version,
        author=body.author,
        message=body.message,
        changes=body.change_fields(),
        fuzzy=body.fuzzy.plain() if body.fuzzy is not None else None,
        **_options(request),
    )


@router.put(
    "/{name}/parameters/{param}/definition",
    operation_id="change_parameter_definition",
    response_model=VersionInfo,
    status_code=201,
    summary="Change a parameter's definition (kind, units, limits) as a new version",
    responses={**_404, **_409_STALE, **_422_PROBLEMS},
)
def change_parameter_definition(
    name: Name,
    param: Annotated[str, PathParam(max_length=MAX_NAME_LENGTH, examples=["AMT_SyncRate_rpmps"])],
    body: DefinitionChange,
    request: Request,
    session: SessionDep,
):
    """The plausibility schema of one parameter — ``kind``, ``unit``, ``unit_x``, ``unit_y``, ``min``,
    ``max`` — is changed only here, never inside a value edit; the values are checked against the new
    definition and ``message`` records why.  A new version head+1, as for an edit."""
    opts = _options(request)
    return store.change_definition(
        session, name, param, base_version=body.base_version, author=body.author, message=body.message,
        fields=body.fields(), derive=opts["derive"], limits=opts["limits"],
    )


@router.post(
    "/{name}/versions/{n}/release",
    operation_id="release_version",
    response_model=VersionInfo,
    summary="Release (freeze) a version as the reference",
    responses=_404,
)
def release_version(
    name: Name, n: Number, session: SessionDep,
    author: Annotated[str | None, Query(min_length=1, max_length=200, pattern=_SINGLE_LINE)] = None
):
    """Freeze version ``n``: it can no longer be changed or deleted and becomes the reference version
    (INCA's reference page).  Releasing twice is fine."""
    return store.release_version(session, name, n, author=author)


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
    return store.diff_versions(session, name, from_, to)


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
    return store.parameter_history(session, name, param)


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
    content, media_type, filename = store.export_version(session, name, n, format.value)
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
    author: Annotated[str, Form(min_length=1, max_length=200, pattern=_SINGLE_LINE)],
    message: Annotated[str, Form(max_length=TEXT_LIMITS["message"], pattern=_MULTI_LINE)] = "",
    base_version: Annotated[int | None, Form(ge=1, le=MAX_VERSION)] = None,
):
    """The file's parameters become changes onto ``base_version`` (default head): parameters the base has
    are replaced, new ones are added (``report.added``), nothing is removed; blocks the model cannot hold
    are listed in ``report.skipped`` with the reason."""
    limit = _upload_limit(request)
    content = file.file.read(limit + 1)
    if len(content) > limit:
        raise TooLarge(f"upload of more than {limit} bytes exceeds the limit of {limit} bytes")
    info, report = store.import_file(
        session,
        name,
        file.filename or "upload",
        content,
        author=author,
        message=message,
        base_version=base_version,
        **_options(request),
    )
    return ImportResult(version=info, report=report)
