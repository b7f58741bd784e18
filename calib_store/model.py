"""The calibration dataset: named parameters and a fuzzy system.

This module is pure data (pydantic models, no database, no FastAPI): the simulator, the store, the
file formats and the API all speak it.  A map's ``values`` are indexed ``values[iy][ix]`` — one row
per y breakpoint, as in DCM ``KENNFELD`` and CDF ``VG`` groups.

Kinds of parameter
------------------
numeric: ``scalar`` (a number), ``array`` (a list, or a list of equal rows), ``curve`` (values over
``x``), ``map`` (rows over ``x``, one per ``y`` breakpoint) and ``axis`` (a shared axis: the strictly
increasing breakpoints that curves and maps refer to, DCM ``STUETZSTELLENVERTEILUNG``, CDF ``COM_AXIS``);
text: ``text`` (a string, DCM ``TEXTSTRING``, CDF ``ASCII``), ``enum`` (one text of a verbal table,
DCM ``FESTWERT … TEXT``, CDF ``VALUE`` with ``VT``) and ``boolean`` (``true``/``false``, CDF ``BOOLEAN``).

Shared axes
-----------
A curve or map either owns its axis (``x_axis`` ``"std"``, or ``"fix"`` for a fixed axis: DCM
``FESTKENNLINIE``/``FESTKENNFELD``, CDF ``FIX_AXIS``) or refers to an ``axis`` parameter by name
(``x_ref``/``y_ref``: DCM ``*SSTX``/``*SSTY``, CDF ``COM_AXIS`` with ``SW-INSTANCE-REF``).  ``x_axis``
``"com"`` marks a group table (DCM ``GRUPPENKENNLINIE``/``GRUPPENKENNFELD``) even when its axis parameter
is not in the dataset; the DCM block type follows ``x_axis``/``y_axis``, the link follows ``x_ref``.  ``x``/``y`` always hold the breakpoints; for a linked axis they
are the referenced parameter's values, kept equal by the store (:mod:`calib_store.axes`): editing the
axis parameter changes every table that refers to it.

Fields added after schema 2 (axis links, text kinds, display name, comment, variants, category) have
defaults and are left out of the canonical form while at their default (:func:`canonical_dump`), so the
content hash of every dataset stored before them is unchanged.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

ParameterKind = Literal["scalar", "array", "curve", "map", "axis", "text", "enum", "boolean"]
#: kinds whose ``values`` are numbers
NUMERIC_KINDS = ("scalar", "array", "curve", "map", "axis")
#: kinds whose ``values`` are a text (``text``, ``enum``) or a truth value (``boolean``)
TEXT_KINDS = ("text", "enum", "boolean")
AxisType = Literal["std", "fix", "com"]
Number = float


class VerbalEntry(BaseModel):
    """One entry of an enum's verbal table: the ECU's integer ``value`` and its ``text``."""

    model_config = ConfigDict(extra="forbid")

    value: int
    text: str


class FileHistoryEntry(BaseModel):
    """A change-history entry carried by an imported file (CDF ``CS-ENTRY``), kept for its export."""

    model_config = ConfigDict(extra="forbid")

    state: str = ""
    date: str = ""
    csus: str = ""
    cspr: str = ""
    cswp: str = ""
    csto: str = ""
    cstv: str = ""
    cspi: str = ""
    csdi: str = ""
    remark: str = ""


class FunctionInfo(BaseModel):
    """A function (DCM ``FKT name "version" "long name"``, CDF feature with ``REVISION``)."""

    model_config = ConfigDict(extra="forbid")

    version: str = ""
    description: str = ""


class Parameter(BaseModel):
    """One calibration parameter.

    Attributes
    ----------
    name : str
        Identifier, valid in DCM and CDF (``[A-Za-z_][A-Za-z0-9_.]*``, array elements ``name[3]``).
    kind : {"scalar", "array", "curve", "map", "axis", "text", "enum", "boolean"}
        ``scalar``: ``values`` is a number; ``array``: a list; ``curve``: a list over ``x``;
        ``map``: a list of rows (one per ``y`` breakpoint), each over ``x``; ``axis``: the list of
        breakpoints of a shared axis; ``text``/``enum``: a string; ``boolean``: true or false.
    unit, unit_x, unit_y : str
        Units of the values and of the axes.
    x_label, y_label : str
        Physical quantity of each axis (``"pedal"``, ``"mass"``...), shown in editors.
    group : str
        Function group (DCM ``FUNKTION``), e.g. ``"ShiftSchedule"``.
    min, max : float or None
        Hard limits of the values.
    derived : bool
        ``True`` when the parameter is computed from others (the compiled fuzzy offset map): it is
        stored and exported, but not edited directly.
    x_axis, y_axis : {"std", "fix", "com"}
        The block type of a curve's or map's axis: its own (``std``), fixed (``fix``: DCM ``FEST*``), or
        shared (``com``: DCM ``GRUPPEN*``).
    x_ref, y_ref : str or None
        Name of the shared ``axis`` parameter the axis refers to.
    verbal : list of VerbalEntry
        An enum's verbal table (value → text); may be empty when the file did not carry it.
    display_name : str
        Display name (DCM ``DISPLAYNAME``, CDF ``DISPLAY-NAME``).
    comment : str
        Free comment lines of the block (DCM ``*`` lines inside the block), one per line.
    variants : dict
        Variant values by criterion (DCM ``VAR crit=value``), kept as in the file.
    category : str
        The file's category when it differs from the one the kind implies (CDF ``VALUE_ARRAY``,
        ``DEPENDENT_VALUE``, ``CURVE_AXIS``), so that an export writes it back.
    history : list of FileHistoryEntry
        Change history the imported file carried for this parameter (CDF ``SW-CS-HISTORY``).
    """

    model_config = ConfigDict(extra="forbid")

    name: str
    kind: ParameterKind
    description: str = ""
    group: str = ""
    unit: str = ""
    unit_x: str = ""
    unit_y: str = ""
    x_label: str = ""
    y_label: str = ""
    x: list[Number] | None = None
    y: list[Number] | None = None
    values: Number | list[Number] | list[list[Number]] | bool | str
    min: Number | None = None
    max: Number | None = None
    derived: bool = False
    x_axis: AxisType = "std"
    y_axis: AxisType = "std"
    x_ref: str | None = None
    y_ref: str | None = None
    verbal: list[VerbalEntry] = Field(default_factory=list)
    display_name: str = ""
    comment: str = ""
    variants: dict[str, Number | str] = Field(default_factory=dict)
    category: str = ""
    history: list[FileHistoryEntry] = Field(default_factory=list)

    def canonical(self) -> dict[str, Any]:
        """The canonical form hashed for the content hash (see :func:`canonical_dump`)."""
        return canonical_dump(self)


#: fields added after schema 2, omitted from the canonical form while at their default
_LATE_FIELDS: dict[str, object] = {
    "x_axis": "std",
    "y_axis": "std",
    "x_ref": None,
    "y_ref": None,
    "verbal": [],
    "display_name": "",
    "comment": "",
    "variants": {},
    "category": "",
    "history": [],
}


def dataset_extras(ds: Dataset) -> dict[str, Any]:
    """The dataset-level late fields that are set (``functions``, ``header``, ``origin``), canonical form."""
    out: dict[str, Any] = {}
    if ds.functions:
        out["functions"] = {k: ds.functions[k].model_dump() for k in sorted(ds.functions)}
    if ds.header:
        out["header"] = ds.header
    if ds.origin:
        out["origin"] = dict(sorted(ds.origin.items()))
    return out


def canonical_dump(p: Parameter) -> dict[str, Any]:
    """``p.model_dump()`` without the late fields that hold their default (hash-stable across schemas)."""
    d = p.model_dump()
    for f, default in _LATE_FIELDS.items():
        if d.get(f) == default:
            d.pop(f, None)
    return d


class FuzzySet(BaseModel):
    """A triangular membership function ``trimf(a, b, c)`` with ``a <= b <= c``."""

    model_config = ConfigDict(extra="forbid")

    name: str
    a: Number
    b: Number
    c: Number


class FuzzyVariable(BaseModel):
    """A fuzzy input or output: its universe ``[lo, hi]`` and its sets."""

    model_config = ConfigDict(extra="forbid")

    name: str
    unit: str = ""
    universe: tuple[Number, Number]
    sets: list[FuzzySet]


class FuzzySystem(BaseModel):
    """Mamdani system of section 4: inputs mass and gradient, output shift-point offset.

    ``rules[i][j]`` is the name of the output set fired by gradient set ``i`` and mass set ``j``
    (rows follow ``grade.sets``, columns follow ``mass.sets``: Table 2 of the paper).
    """

    model_config = ConfigDict(extra="forbid")

    mass: FuzzyVariable
    grade: FuzzyVariable
    offset: FuzzyVariable
    rules: list[list[str]]
    defuzzify: Literal["centroid"] = "centroid"
    output_resolution: Number = Field(0.05, description="output universe step, in the offset's unit")


class Dataset(BaseModel):
    """A complete calibration: parameters by name, and the fuzzy system."""

    model_config = ConfigDict(extra="forbid")

    parameters: dict[str, Parameter]
    fuzzy: FuzzySystem | None = None
    functions: dict[str, FunctionInfo] = Field(
        default_factory=dict, description="function groups with version and long name (DCM FUNKTIONEN)"
    )
    header: str = Field("", description="file comment of an imported file (DCM header lines)")
    origin: dict[str, str] = Field(
        default_factory=dict, description="CDF SW-INSTANCE-TREE-ORIGIN (symbolic_file, data_file)"
    )

    def content_hash(self) -> str:
        """SHA-256 of the canonical JSON of the dataset (order of parameters ignored)."""
        canon = {
            "parameters": {k: canonical_dump(self.parameters[k]) for k in sorted(self.parameters)},
            "fuzzy": self.fuzzy.model_dump() if self.fuzzy is not None else None,
            **dataset_extras(self),
        }
        blob = json.dumps(canon, sort_keys=True, separators=(",", ":"), allow_nan=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def get(self, name: str) -> Parameter:
        """The parameter ``name``; ``KeyError`` naming it if the dataset lacks it."""
        try:
            return self.parameters[name]
        except KeyError:
            raise KeyError(f"calibration dataset has no parameter {name!r}") from None
