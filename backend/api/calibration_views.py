"""Read-only views of calibrations that the dashboard's workbench needs: a parameter's values across
versions and who released a version.  (The calibration resource itself is ``backend.api.calibrations``.)"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import APIRouter
from fastapi import Path as PathParam
from pydantic import BaseModel

from backend.api.deps import SessionDep
from backend.api.paths import VersionNumber
from backend.services.parameter_values import parameter_values
from calib_store.release_record import ReleaseRecord, release_record

router = APIRouter(prefix="/calibrations", tags=["calibrations"])

Name = Annotated[str, PathParam(max_length=200, examples=["paper-default"])]
Param = Annotated[str, PathParam(max_length=200, examples=["SHFT_Up12_kmh"])]
Number = VersionNumber


class ParameterValue(BaseModel):
    version: int
    author: str
    message: str
    created_at: datetime
    change: Literal["added", "changed", "removed"]
    released: bool
    parameter: dict[str, Any] | None


@router.get(
    "/{name}/parameters/{param}/values",
    operation_id="parameter_values",
    response_model=list[ParameterValue],
    summary="A parameter's value in every version that changed it",
    responses={404: {"description": "unknown calibration, or the parameter never existed"}},
)
def get_parameter_values(name: Name, param: Param, session: SessionDep):
    """The history of ``param`` (as ``/history``) with the parameter as it was in each of those versions
    (``null`` once removed).  ``@fuzzy`` is the fuzzy system."""
    return parameter_values(session, name, param)


@router.get(
    "/{name}/versions/{n}/release",
    operation_id="version_release",
    response_model=ReleaseRecord,
    summary="Whether a version is released, by whom and when",
    responses={404: {"description": "unknown calibration or version"}},
)
def get_release(name: Name, n: Number, session: SessionDep):
    """Release state of version ``n``: ``released``, ``released_at``, ``released_by`` and the calibration's
    reference version."""
    return release_record(session, name, n)
