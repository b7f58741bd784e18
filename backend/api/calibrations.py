"""``/api/calibrations``: versioned calibration datasets, diffs, history, export and import.

Thin handlers over :mod:`calib_store.store`: they translate the request into a store call and return its
result.  Store errors pass through to the application, which maps them to statuses in one table
(:mod:`backend.app.errors`).  A value edit (``POST .../versions``, imports) cannot change a parameter's
definition (kind, units, limits): that is ``PUT .../parameters/{param}/definition``, an operation of its own.

The router is mounted under ``/api`` by ``backend.main`` (``prefix="/calibrations"`` here).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, File, Form, Query, Request, UploadFile
from fastapi import Path as PathParam
from fastapi.responses import Response

from backend.api.calibration_schemas import (  # noqa: F401  (re-exported for clients of this module)
    _409_STALE,
    _422_PROBLEMS,
    _AUTHOR_IGNORED,
    _MULTI_LINE,
    _SINGLE_LINE,
    CreateCalibration,
    CreateVersion,
    DefinitionChange,
    ExportFormat,
    FuzzySystemEdit,
    ImportPreview,
    ImportResult,
    Name,
    Number,
    ParameterEdit,
    TextEncoding,
    VersionDetail,
    _404,
    _err,
)
from backend.api.deps import SessionDep
from backend.api.paths import MAX_VERSION
from backend.services.auth import Actor
from backend.services.calibrations import edit_options
from backend.services.security import check_upload
from calib_store import store
from calib_store.diff import Diff
from calib_store.errors import TooLarge
from calib_store.info import CalibrationInfo, HistoryEntry, VersionInfo
from calib_store.validation import MAX_NAME_LENGTH, TEXT_LIMITS

router = APIRouter(prefix="/calibrations", tags=["calibrations"])

#: changed cells a diff lists per parameter unless asked for more: a 256 × 256 map with every cell changed
#: is 65,536 cells, megabytes of JSON that nobody reads cell by cell; the summary and the count cover all
DEFAULT_DIFF_CELLS = 1000
MAX_DIFF_CELLS = 100_000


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
def create_calibration(body: CreateCalibration, request: Request, session: SessionDep, actor: Actor):
    """A new calibration whose version 1 copies ``from_calibration`` (default ``paper-default``) at
    ``from_version`` (default its head)."""
    return store.create_calibration(
        session,
        body.name,
        author=actor.name,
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
def create_version(name: Name, body: CreateVersion, request: Request, session: SessionDep, actor: Actor):
    """Version head+1 = ``base_version`` + ``changes`` (+ ``fuzzy``).  Refused with 409 and the diff when
    ``base_version`` is not the head (also when it moved while the server was compiling the fuzzy system),
    with 422 and every problem otherwise; nothing is written in either case."""
    return store.create_version(
        session,
        name,
        base_version=body.base_version,
        author=actor.name,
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
    actor: Actor,
):
    """The plausibility schema of one parameter — ``kind``, ``unit``, ``unit_x``, ``unit_y``, ``min``,
    ``max`` — is changed only here, never inside a value edit; the values are checked against the new
    definition and ``message`` records why.  A new version head+1, as for an edit."""
    opts = _options(request)
    return store.change_definition(
        session,
        name,
        param,
        base_version=body.base_version,
        author=actor.name,
        message=body.message,
        fields=body.fields(),
        derive=opts["derive"],
        limits=opts["limits"],
    )


@router.post(
    "/{name}/versions/{n}/release",
    operation_id="release_version",
    response_model=VersionInfo,
    summary="Release (freeze) a version as the reference",
    responses=_404,
)
def release_version(name: Name, n: Number, request: Request, session: SessionDep, actor: Actor):
    """Freeze version ``n``: it can no longer be changed or deleted and becomes the reference version
    (INCA's reference page); the signed-in releaser is recorded.  Releasing twice is fine (the first
    release stands).  With ``SHIFTCAL_FOUR_EYES_RELEASE`` the author of version ``n`` cannot release it
    (403)."""
    four_eyes = bool(_settings(request).four_eyes_release)
    return store.release_version(session, name, n, author=actor.name, four_eyes=four_eyes)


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
    cells_limit: Annotated[
        int,
        Query(
            ge=0,
            le=MAX_DIFF_CELLS,
            description="list at most this many changed cells per parameter (``cell_count`` and ``delta`` "
            "always cover all of them)",
        ),
    ] = DEFAULT_DIFF_CELLS,
    cells_offset: Annotated[
        int, Query(ge=0, le=10**9, description="skip this many changed cells (reading order): the next page")
    ] = 0,
    parameter: Annotated[
        str | None,
        Query(min_length=1, max_length=200, description="only this parameter (to page through its cells)"),
    ] = None,
):
    """Per parameter and per cell (old, new), axis changes, added and removed parameters, and whether the
    fuzzy system changed, from version ``from`` to version ``to``.

    A large table lists its first ``cells_limit`` changed cells (reading order, row by row), with
    ``cell_count`` (all changed cells) and ``delta`` (max |Δ|, mean, min and max of new − old); the next
    page is ``?parameter=NAME&cells_offset=…``."""
    return store.diff_versions(
        session, name, from_, to, max_cells=cells_limit, cells_offset=cells_offset, parameter=parameter
    )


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
    encoding: Annotated[
        TextEncoding,
        Query(description="DCM text encoding: ascii (transliterated, default), latin-1 or utf-8"),
    ] = TextEncoding.ascii,
):
    """Version ``n`` as DCM, CDFX (with the version chain's history), CSV, JSON or C header; download
    named ``{name}_v{n}.{ext}``."""
    content, media_type, filename = store.export_version(session, name, n, format.value, encoding=encoding.value)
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
        415: _err("not a .dcm, .cdfx or .json file", "file: x.exe: only .cdfx, .dcm, .json files can be imported"),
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
    author: Annotated[
        str | None,
        Form(min_length=1, max_length=200, pattern=_SINGLE_LINE, deprecated=True, description=_AUTHOR_IGNORED),
    ] = None,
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
    check_upload(file.filename or "upload", content, limit)
    info, report = store.import_file(
        session,
        name,
        file.filename or "upload",
        content,
        author=actor.name,
        message=message,
        base_version=base_version,
        **_options(request),
    )
    return ImportResult(version=info, report=report)


@router.post(
    "/{name}/import/preview",
    operation_id="preview_import",
    response_model=ImportPreview,
    summary="What importing a DCM, CDFX or JSON file would change (nothing is written)",
    responses={
        **_404,
        413: _err("file larger than the upload limit", "upload of 6000000 bytes exceeds the limit of 5000000 bytes"),
        422: _err("unparsable file", {"message": "cannot read the CDFX file: not well-formed XML", "problems": []}),
    },
)
def preview_import(
    name: Name,
    request: Request,
    session: SessionDep,
    file: Annotated[UploadFile, File(description="DCM (.dcm), CDFX (.cdfx) or JSON (.json) file")],
    base_version: Annotated[int | None, Form(ge=1, le=MAX_VERSION)] = None,
):
    """The import report (imported, added, changed, skipped with the reason, notes), the diff from
    ``base_version`` (default head) to the dataset the import would store, and its plausibility problems.
    Save with ``POST /{name}/import`` and the same ``base_version``; 409 there if someone wrote first."""
    limit = _upload_limit(request)
    content = file.file.read(limit + 1)
    if len(content) > limit:
        raise TooLarge(f"upload of more than {limit} bytes exceeds the limit of {limit} bytes")
    opts = _options(request)
    base, report, diff, problems = store.preview_import(
        session,
        name,
        file.filename or "upload",
        content,
        base_version=base_version,
        derive=opts["derive"],
        limits=opts.get("limits", store.Limits()),
    )
    return ImportPreview(base_version=base, report=report, diff=diff, problems=problems)
