"""The calibration dataset: named parameters (scalar, array, curve, map) and a fuzzy system.

This module is pure data (pydantic models, no database, no FastAPI): the simulator, the store, the
file formats and the API all speak it.  A map's ``values`` are indexed ``values[iy][ix]`` — one row
per y breakpoint, as in DCM ``KENNFELD`` and CDF ``VG`` groups.
"""

from __future__ import annotations

import hashlib
import json
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

ParameterKind = Literal["scalar", "array", "curve", "map"]
Number = float


class Parameter(BaseModel):
    """One calibration parameter.

    Attributes
    ----------
    name : str
        Identifier, valid in C, DCM and CDF (``[A-Za-z_][A-Za-z0-9_]*``).
    kind : {"scalar", "array", "curve", "map"}
        ``scalar``: ``values`` is a number; ``array``: a list; ``curve``: a list over ``x``;
        ``map``: a list of rows (one per ``y`` breakpoint), each over ``x``.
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
    values: Number | list[Number] | list[list[Number]]
    min: Number | None = None
    max: Number | None = None
    derived: bool = False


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

    def content_hash(self) -> str:
        """SHA-256 of the canonical JSON of the dataset (order of parameters ignored)."""
        canon = {
            "parameters": {k: self.parameters[k].model_dump() for k in sorted(self.parameters)},
            "fuzzy": self.fuzzy.model_dump() if self.fuzzy is not None else None,
        }
        blob = json.dumps(canon, sort_keys=True, separators=(",", ":"), allow_nan=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def get(self, name: str) -> Parameter:
        """The parameter ``name``; ``KeyError`` naming it if the dataset lacks it."""
        try:
            return self.parameters[name]
        except KeyError:
            raise KeyError(f"calibration dataset has no parameter {name!r}") from None
