"""Request and response models of ``/api/calibrations`` (and the documented error examples).

Bounds on texts, names and fuzzy systems are stated here, so that the OpenAPI schema tells clients what
the store will refuse (``calib_store.validation`` holds the same limits and checks them again).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Any

from fastapi import Path as PathParam
from pydantic import BaseModel, ConfigDict, Field

from backend.api.paths import VersionNumber
from backend.services.schemas import NotBool
from calib_store.diff import Diff
from calib_store.formats.common import ImportReport
from calib_store.info import VersionInfo
from calib_store.model import AxisType, Dataset, FuzzySet, FuzzySystem, FuzzyVariable, ParameterKind, VerbalEntry
from calib_store.validation import (
    MAX_FUZZY_INPUT_SETS,
    MAX_FUZZY_OUTPUT_SETS,
    MAX_NAME_LENGTH,
    TEXT_LIMITS,
    TEXT_MAX_CHARS,
    Problem,
)

_SINGLE_LINE = r"^[^\x00-\x08\x0a-\x1f\x7f-\x9f\u2028\u2029]*$"
_MULTI_LINE = r"^[^\x00-\x08\x0b-\x1f\x7f-\x9f\u2028\u2029]*$"
Author = Annotated[str, Field(min_length=1, max_length=TEXT_LIMITS["author"], pattern=_SINGLE_LINE)]
_AUTHOR_IGNORED = "ignored: the signed-in user is recorded as the author"
IgnoredAuthor = Annotated[Author | None, Field(deprecated=True, description=_AUTHOR_IGNORED)]
Message = Annotated[
    str,
    Field(
        max_length=TEXT_LIMITS["message"],
        pattern=_MULTI_LINE,
        description="why (line feeds allowed, no other control characters)",
    ),
]
#: parameter identifiers, array elements ``name[3]`` included (as :data:`calib_store.validation.NAME_RE`)
_PARAM_NAME = r"^[A-Za-z_][A-Za-z0-9_.]*(?:\[[0-9]+\][A-Za-z0-9_.]*)*$"
ParamName = Annotated[str, Field(min_length=1, max_length=MAX_NAME_LENGTH, pattern=_PARAM_NAME)]


def _strict_names(schema: dict) -> None:
    """Parameter names as keys: only identifiers, stated as ``propertyNames``, and every value's schema as
    ``additionalProperties`` (pydantic writes the key's pattern as ``patternProperties``, which alone would
    allow any key, and which client generators such as openapi-python-client ignore: with
    ``additionalProperties: false`` beside it their ``changes`` could hold nothing)."""
    for value_schema in schema.pop("patternProperties", {}).values():
        schema["additionalProperties"] = value_schema
    schema.setdefault("propertyNames", {})["pattern"] = _PARAM_NAME


#: a text value of a ``text`` or ``enum`` parameter (one line, tab allowed)
TextValue = Annotated[str, Field(max_length=TEXT_MAX_CHARS, pattern=_SINGLE_LINE)]
Values = float | list[float] | list[list[float]] | bool | TextValue


class ParameterEdit(BaseModel):
    """An edit of one parameter (a value of ``changes`` in :class:`CreateVersion`): the fields to set (an
    existing parameter: only the given ones change; a new one: ``kind`` and ``values`` at least), or
    ``{"remove": true}``.  ``kind``, ``unit``, ``unit_x``, ``unit_y``, ``min`` and ``max`` of an existing
    parameter are its definition: a value edit must leave them as they are (see
    ``PUT .../parameters/{param}/definition``).  What a diff says changed is
    :class:`calib_store.diff.ParameterChange`, another model."""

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
    verbal: list[VerbalEntry] | None = None
    display_name: Annotated[str, Field(max_length=TEXT_LIMITS["display_name"], pattern=_SINGLE_LINE)] | None = None
    x_ref: ParamName | None = None
    y_ref: ParamName | None = None
    x_axis: AxisType | None = None
    y_axis: AxisType | None = None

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
    description: Annotated[str, Field(max_length=TEXT_LIMITS["description"], pattern=_MULTI_LINE)] = ""
    from_calibration: str = Field("paper-default", max_length=128)
    from_version: Annotated[int | None, NotBool] = Field(
        None, ge=1, le=2**31 - 1, description="source version (default: its head)"
    )
    author: IgnoredAuthor = None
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
                    "message": "later 1→2 upshift at full pedal",
                    "changes": {"SHFT_Up12_kmh": {"values": [10.0, 12.0, 15.0, 18.0, 21.0, 24.0]}},
                }
            ]
        },
    )

    base_version: Annotated[int, NotBool] = Field(
        ge=1, le=2**31 - 1, description="the version the edit started from; must be the head"
    )
    author: IgnoredAuthor = None
    message: Message = ""
    changes: dict[ParamName, ParameterEdit | None] = Field(
        default_factory=dict, max_length=20_000, json_schema_extra=_strict_names
    )

    def change_fields(self) -> dict[str, dict[str, Any] | None]:
        return {k: (v.fields() if v is not None else None) for k, v in self.changes.items()}

    fuzzy: FuzzySystemEdit | None = None


class DefinitionChange(BaseModel):
    """Body of ``PUT /api/calibrations/{name}/parameters/{param}/definition``: the new definition.

    Only the fields given change (``null`` clears a limit).  ``values``, ``x`` and ``y`` may come along
    where the new kind or limits need them.  ``message`` (the reason) is required.
    """

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [{"base_version": 1, "message": "actuator spec sheet rev. C", "min": 100.0, "max": 5000.0}]
        },
    )

    base_version: Annotated[int, NotBool] = Field(
        ge=1, le=2**31 - 1, description="the version the change started from; the head"
    )
    author: IgnoredAuthor = None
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
        return {k: getattr(self, k) for k in self.model_fields_set if k not in ("base_version", "author", "message")}


class VersionDetail(VersionInfo):
    """A version with its complete dataset."""

    dataset: Dataset


class ImportResult(BaseModel):
    """Answer of an import: the new version and what was imported, added, skipped."""

    version: VersionInfo
    report: ImportReport


class ImportPreview(BaseModel):
    """Answer of an import preview: what saving the file onto ``base_version`` would write (nothing is)."""

    base_version: int
    report: ImportReport
    diff: Diff
    problems: list[Problem] = Field(
        default_factory=list, description="plausibility problems: saving would be refused with 422"
    )


class TextEncoding(StrEnum):
    ascii = "ascii"
    latin_1 = "latin-1"
    utf_8 = "utf-8"


class ExportFormat(StrEnum):
    dcm = "dcm"
    cdfx = "cdfx"
    csv = "csv"
    json = "json"
    h = "h"


Name = Annotated[str, PathParam(max_length=128, examples=["paper-default"], description="calibration name")]
Number = VersionNumber


#: the ``responses=`` of a route: status → OpenAPI response object
Responses = dict[int | str, dict[str, Any]]


def _err(description: str, example: Any) -> dict[str, Any]:
    return {"description": description, "content": {"application/json": {"example": {"detail": example}}}}


_404: Responses = {404: _err("unknown calibration or version", "calibration 'x' not found")}
_409_STALE: Responses = {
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
_422_PROBLEMS: Responses = {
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
