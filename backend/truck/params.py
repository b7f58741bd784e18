"""Builders for calibration parameters: each concept module declares its own, with units and limits."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from calib_store.model import Dataset, Parameter

Floats = Sequence[float] | np.ndarray
"""Numbers of a table: a list or a one-dimensional array."""


def _floats(values: Floats) -> list[float]:
    return [float(v) for v in values]


def scalar(
    name: str,
    value: float,
    *,
    unit: str,
    group: str,
    description: str,
    min: float | None = None,
    max: float | None = None,
) -> Parameter:
    """A scalar parameter (DCM ``FESTWERT``)."""
    return Parameter(
        name=name, kind="scalar", values=float(value), unit=unit, group=group, description=description, min=min, max=max
    )


def array(
    name: str,
    values: Floats,
    *,
    unit: str,
    group: str,
    description: str,
    x_label: str = "index",
    min: float | None = None,
    max: float | None = None,
) -> Parameter:
    """A one-dimensional array (DCM ``FESTWERTEBLOCK``)."""
    return Parameter(
        name=name,
        kind="array",
        values=_floats(values),
        unit=unit,
        group=group,
        description=description,
        x_label=x_label,
        min=min,
        max=max,
    )


def curve(
    name: str,
    x: Floats,
    values: Floats,
    *,
    unit: str,
    unit_x: str,
    x_label: str,
    group: str,
    description: str,
    min: float | None = None,
    max: float | None = None,
) -> Parameter:
    """A curve over one axis (DCM ``KENNLINIE``)."""
    return Parameter(
        name=name,
        kind="curve",
        x=_floats(x),
        values=_floats(values),
        unit=unit,
        unit_x=unit_x,
        x_label=x_label,
        group=group,
        description=description,
        min=min,
        max=max,
    )


def table_map(
    name: str,
    x: Floats,
    y: Floats,
    values,
    *,
    unit: str,
    unit_x: str,
    unit_y: str,
    x_label: str,
    y_label: str,
    group: str,
    description: str,
    min: float | None = None,
    max: float | None = None,
    derived: bool = False,
) -> Parameter:
    """A map over two axes, ``values[iy][ix]`` (DCM ``KENNFELD``)."""
    rows = [_floats(row) for row in np.asarray(values, dtype=float)]
    return Parameter(
        name=name,
        kind="map",
        x=_floats(x),
        y=_floats(y),
        values=rows,
        unit=unit,
        unit_x=unit_x,
        unit_y=unit_y,
        x_label=x_label,
        y_label=y_label,
        group=group,
        description=description,
        min=min,
        max=max,
        derived=derived,
    )


def value(ds: Dataset, name: str) -> float:
    """A scalar parameter's value as float (a boolean as 0/1, an enum as the value of its text)."""
    p = ds.get(name)
    if p.kind == "boolean":  # a switch: 1.0 or 0.0
        return 1.0 if p.values is True else 0.0
    if p.kind == "enum":  # a choice: the integer its text stands for in the verbal table
        for e in p.verbal:
            if e.text == p.values:
                return float(e.value)
        raise ValueError(f"parameter {name!r}: {p.values!r} is not in its verbal table")
    v = p.values
    if p.kind != "scalar" or isinstance(v, bool) or not isinstance(v, float | int):
        raise ValueError(f"parameter {name!r} must be a scalar, is a {p.kind}")
    return float(v)


def values(ds: Dataset, name: str) -> np.ndarray:
    """An array, curve or map parameter's values as a float64 array (maps: shape (ny, nx))."""
    p = ds.get(name)
    if p.kind == "scalar":
        raise ValueError(f"parameter {name!r} must be an array, curve or map, is a scalar")
    return np.asarray(p.values, dtype=np.float64)


def axis(ds: Dataset, name: str, which: str = "x") -> np.ndarray:
    """The ``x`` or ``y`` axis of a curve or map as a float64 array."""
    p = ds.get(name)
    ax = p.x if which == "x" else p.y
    if ax is None:
        raise ValueError(f"parameter {name!r} has no {which} axis")
    return np.asarray(ax, dtype=np.float64)
