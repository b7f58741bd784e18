"""Differences between two datasets: per parameter, per cell, axis changes, added and removed.

Pure functions on :class:`calib_store.model.Dataset`; the store adds the version numbers.
"""

from __future__ import annotations

from typing import Any, cast

from pydantic import BaseModel, Field

from calib_store.model import Dataset, Parameter

_META_FIELDS = (
    "kind",
    "description",
    "group",
    "unit",
    "unit_x",
    "unit_y",
    "x_label",
    "y_label",
    "min",
    "max",
    "derived",
    "x_axis",
    "y_axis",
    "x_ref",
    "y_ref",
    "verbal",
    "display_name",
    "comment",
    "variants",
    "category",
    "history",
)
_DATASET_FIELDS = ("functions", "header", "origin")


class CellChange(BaseModel):
    """A value cell that differs: ``cell`` is ``[]`` (scalar), ``[i]`` or ``[iy, ix]``."""

    cell: list[int]
    old: float | bool | str | None
    new: float | bool | str | None


class AxisChange(BaseModel):
    """A breakpoint that differs; ``old``/``new`` is None where the axis got shorter/longer."""

    axis: str
    index: int
    old: float | None
    new: float | None


class ParameterChange(BaseModel):
    """How one parameter differs.

    ``fields`` names every changed attribute (``values``, ``x``, ``y``, ``unit``, ``min``...).  ``cells``
    lists changed value cells when the shapes agree; when the shape changed, ``old``/``new`` carry the
    whole old and new values instead.  ``meta`` maps each changed metadata field to ``[old, new]``.
    ``shared_axes`` maps ``"x"``/``"y"`` to the shared axis parameter when that axis changed because the
    axis parameter changed (the table itself was not edited).
    """

    parameter: str
    fields: list[str]
    cells: list[CellChange] = Field(default_factory=list)
    axis_changes: list[AxisChange] = Field(default_factory=list)
    meta: dict[str, list[Any]] = Field(default_factory=dict)
    shared_axes: dict[str, str] = Field(default_factory=dict)
    old: Any = None
    new: Any = None


class Diff(BaseModel):
    """Difference from version ``from_version`` to ``to_version`` (docs/API.md ``Diff``)."""

    from_version: int | None = None
    to_version: int | None = None
    changed: list[ParameterChange] = Field(default_factory=list)
    added: list[str] = Field(default_factory=list)
    removed: list[str] = Field(default_factory=list)
    fuzzy_changed: bool = False
    dataset_changed: list[str] = Field(
        default_factory=list, description="dataset-level fields that differ (functions, header, origin)"
    )

    @property
    def empty(self) -> bool:
        """True when both datasets are identical."""
        return not (self.changed or self.added or self.removed or self.fuzzy_changed or self.dataset_changed)


def _shape(values: Any) -> tuple[int, ...]:
    if not isinstance(values, list):
        return ()
    if values and isinstance(values[0], list):
        return (len(values), *(len(r) for r in values))
    return (len(values),)


def _eq(a: object, b: object) -> bool:
    return a == b or (a != a and b != b)  # NaN equals NaN for diffing purposes


def diff_parameter(a: Parameter, b: Parameter) -> ParameterChange | None:
    """The change from ``a`` to ``b`` (None when equal)."""
    fields: list[str] = []
    meta: dict[str, list[Any]] = {}
    for f in _META_FIELDS:
        va, vb = getattr(a, f), getattr(b, f)
        if va != vb:
            fields.append(f)
            meta[f] = [va, vb]
    axis_changes: list[AxisChange] = []
    shared: dict[str, str] = {}
    for ax in ("x", "y"):
        xa, xb = getattr(a, ax), getattr(b, ax)
        if xa == xb:
            continue
        fields.append(ax)
        ref = getattr(b, f"{ax}_ref")
        if ref is not None and ref == getattr(a, f"{ax}_ref"):
            shared[ax] = ref
        la, lb = list(xa or []), list(xb or [])
        for i in range(max(len(la), len(lb))):
            oa = la[i] if i < len(la) else None
            ob = lb[i] if i < len(lb) else None
            if oa is None or ob is None or not _eq(oa, ob):
                axis_changes.append(AxisChange(axis=ax, index=i, old=oa, new=ob))
    cells: list[CellChange] = []
    old = new = None
    if a.values != b.values:
        fields.append("values")
        sa, sb = _shape(a.values), _shape(b.values)
        if sa != sb:
            old, new = a.values, b.values
        elif not isinstance(a.values, list) and not isinstance(b.values, list):  # shape (): one value each
            if not _eq(a.values, b.values):
                cells.append(CellChange(cell=[], old=a.values, new=b.values))
        elif len(sa) == 1:
            vec_a, vec_b = cast(list[float], a.values), cast(list[float], b.values)  # same shape (n,)
            for i, (va, vb) in enumerate(zip(vec_a, vec_b, strict=True)):
                if not _eq(va, vb):
                    cells.append(CellChange(cell=[i], old=va, new=vb))
        else:
            rows_a, rows_b = cast(list[list[float]], a.values), cast(list[list[float]], b.values)  # same rows
            for iy, (ra, rb) in enumerate(zip(rows_a, rows_b, strict=True)):
                for ix, (va, vb) in enumerate(zip(ra, rb, strict=True)):
                    if not _eq(va, vb):
                        cells.append(CellChange(cell=[iy, ix], old=va, new=vb))
        if sa == sb and not cells:  # only NaN-vs-NaN differences
            fields.remove("values")
    if not fields:
        return None
    return ParameterChange(
        parameter=a.name,
        fields=fields,
        cells=cells,
        axis_changes=axis_changes,
        meta=meta,
        shared_axes=shared,
        old=old,
        new=new,
    )


def diff_datasets(a: Dataset, b: Dataset, *, from_version: int | None = None, to_version: int | None = None) -> Diff:
    """Per-parameter, per-cell difference from ``a`` to ``b``.

    Parameters
    ----------
    a, b : Dataset
        Old and new dataset.
    from_version, to_version : int, optional
        Version numbers to record in the result.
    """
    changed = []
    for name in sorted(a.parameters.keys() & b.parameters.keys()):
        pa, pb = a.parameters[name], b.parameters[name]
        if pa == pb:
            continue
        ch = diff_parameter(pa, pb)
        if ch is not None:
            changed.append(ch)
    return Diff(
        from_version=from_version,
        to_version=to_version,
        changed=changed,
        added=sorted(b.parameters.keys() - a.parameters.keys()),
        removed=sorted(a.parameters.keys() - b.parameters.keys()),
        fuzzy_changed=a.fuzzy != b.fuzzy,
        dataset_changed=[f for f in _DATASET_FIELDS if getattr(a, f) != getattr(b, f)],
    )


def changed_parameter_names(a: Dataset | None, b: Dataset) -> dict[str, str]:
    """``{name: "added"|"changed"|"removed"}`` from ``a`` to ``b`` (cheap; for the history index).

    The fuzzy system is reported under the pseudo-name ``@fuzzy``.
    """
    if a is None:
        out = {n: "added" for n in b.parameters}
        if b.fuzzy is not None:
            out["@fuzzy"] = "added"
        return out
    out = {}
    for n, p in b.parameters.items():
        q = a.parameters.get(n)
        if q is None:
            out[n] = "added"
        elif q != p:
            out[n] = "changed"
    for n in a.parameters.keys() - b.parameters.keys():
        out[n] = "removed"
    if a.fuzzy != b.fuzzy:
        out["@fuzzy"] = "added" if a.fuzzy is None else ("removed" if b.fuzzy is None else "changed")
    return out
