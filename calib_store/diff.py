"""Differences between two datasets: per parameter, per cell, axis changes, added and removed.

Pure functions on :class:`calib_store.model.Dataset`; the store adds the version numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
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


class DeltaSummary(BaseModel):
    """``new − old`` over the changed numeric cells of one parameter (in the parameter's unit).

    Cells where either side is NaN or not a number (text, bool) are left out of the figures but counted in
    :attr:`ParameterChange.cell_count`; all figures are None when no such cell is numeric on both sides.
    """

    count: int = Field(description="changed cells with a number on both sides")
    max_abs: float | None = Field(None, description="largest |new − old|")
    mean: float | None = Field(None, description="mean of new − old (signed)")
    min: float | None = Field(None, description="most negative new − old")
    max: float | None = Field(None, description="most positive new − old")


class ParameterChange(BaseModel):
    """How one parameter differs.

    ``fields`` names every changed attribute (``values``, ``x``, ``y``, ``unit``, ``min``...).  ``cells``
    lists changed value cells when the shapes agree, in reading order (row by row); a diff asked for with
    a cell limit lists at most that many, starting at ``cells_offset`` of the ``cell_count`` changed cells,
    and ``delta`` summarises all of them either way.  When the shape changed, ``old``/``new`` carry the
    whole old and new values instead.  ``meta`` maps each changed metadata field to ``[old, new]``.
    ``shared_axes`` maps ``"x"``/``"y"`` to the shared axis parameter when that axis changed because the
    axis parameter changed (the table itself was not edited).
    """

    parameter: str
    fields: list[str]
    cells: list[CellChange] = Field(default_factory=list)
    cell_count: int = Field(0, description="changed value cells in all (``cells`` may list only a page of them)")
    cells_offset: int = Field(0, description="position of ``cells[0]`` among the ``cell_count`` changed cells")
    delta: DeltaSummary | None = Field(None, description="new − old over all changed numeric cells")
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


def _numeric(values: Any) -> np.ndarray | None:
    """``values`` (a list or list of rows) as a float array, or None when a cell is not a plain number."""
    try:
        arr = np.asarray(values)
    except ValueError:  # ragged rows
        return None
    if arr.dtype.kind not in "fiu":  # bool, text, None or ragged rows: compared cell by cell
        return None
    return arr.astype(np.float64, copy=False)


def _changed_cells(va: Any, vb: Any, shape: tuple[int, ...]) -> tuple[np.ndarray, DeltaSummary | None]:
    """Indices (``n × len(shape)``, reading order) of the cells that differ, and their delta summary.

    Numbers are compared as one numpy mask (NaN equals NaN); other cells (text, bool, None) one by one.
    """
    a, b = _numeric(va), _numeric(vb)
    if a is not None and b is not None:
        mask = (a != b) & ~(np.isnan(a) & np.isnan(b))
        idx = np.argwhere(mask)
        d = (b - a)[mask]
        d = d[np.isfinite(d)]
        if not d.size:
            return idx, DeltaSummary(count=0)
        return idx, DeltaSummary(
            count=int(d.size),
            max_abs=float(np.abs(d).max()),
            mean=float(d.mean()),
            min=float(d.min()),
            max=float(d.max()),
        )
    if len(shape) == 1:
        found: list[tuple[int, ...]] = [(i,) for i, (x, y) in enumerate(zip(va, vb, strict=True)) if not _eq(x, y)]
    else:
        found = [
            (iy, ix)
            for iy, (ra, rb) in enumerate(zip(va, vb, strict=True))
            for ix, (x, y) in enumerate(zip(ra, rb, strict=True))
            if not _eq(x, y)
        ]
    return np.asarray(found, dtype=np.int64).reshape(-1, len(shape)), None


def diff_parameter(
    a: Parameter, b: Parameter, *, max_cells: int | None = None, cells_offset: int = 0
) -> ParameterChange | None:
    """The change from ``a`` to ``b`` (None when equal).

    Parameters
    ----------
    a, b : Parameter
        Old and new parameter.
    max_cells : int, optional
        List at most this many changed cells (all when None); ``cell_count`` and ``delta`` still cover all.
    cells_offset : int
        Skip this many changed cells (reading order) before listing: a page of the cell list.
    """
    if max_cells is not None and max_cells < 0:
        raise ValueError(f"max_cells must be >= 0, not {max_cells}")
    if cells_offset < 0:
        raise ValueError(f"cells_offset must be >= 0, not {cells_offset}")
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
    cells: list[Any] = []
    count = 0
    delta: DeltaSummary | None = None
    old = new = None
    if a.values != b.values:
        fields.append("values")
        sa, sb = _shape(a.values), _shape(b.values)
        if sa != sb:
            old, new = a.values, b.values
        elif sa == ():
            if not _eq(a.values, b.values):
                count = 1
                if cells_offset == 0 and max_cells != 0:
                    cells.append(CellChange(cell=[], old=a.values, new=b.values))  # type: ignore[arg-type]
                na, nb = _numeric(a.values), _numeric(b.values)
                if na is not None and nb is not None and np.isfinite(nb - na):
                    d = float(nb - na)
                    delta = DeltaSummary(count=1, max_abs=abs(d), mean=d, min=d, max=d)
        else:
            idx, delta = _changed_cells(a.values, b.values, sa)
            count = len(idx)
            end = count if max_cells is None else min(count, cells_offset + max_cells)
            # plain dicts, validated in one pass when the ParameterChange is built (not one model per cell)
            page = idx[cells_offset:end].tolist()
            va, vb = a.values, b.values
            if len(sa) == 1:
                cells = [{"cell": c, "old": va[c[0]], "new": vb[c[0]]} for c in page]  # type: ignore[index]
            else:
                cells = [{"cell": c, "old": va[c[0]][c[1]], "new": vb[c[0]][c[1]]} for c in page]  # type: ignore[index]
        if sa == sb and not count:  # only NaN-vs-NaN differences
            fields.remove("values")
    if not fields:
        return None
    return ParameterChange(
        parameter=a.name,
        fields=fields,
        cells=cells,
        cell_count=count,
        cells_offset=min(cells_offset, count),
        delta=delta,
        axis_changes=axis_changes,
        meta=meta,
        shared_axes=shared,
        old=old,
        new=new,
    )


def diff_datasets(
    a: Dataset,
    b: Dataset,
    *,
    from_version: int | None = None,
    to_version: int | None = None,
    max_cells: int | None = None,
    cells_offset: int = 0,
    parameter: str | None = None,
) -> Diff:
    """Per-parameter, per-cell difference from ``a`` to ``b``.

    Parameters
    ----------
    a, b : Dataset
        Old and new dataset.
    from_version, to_version : int, optional
        Version numbers to record in the result.
    max_cells : int, optional
        List at most this many changed cells per parameter (all when None); see :func:`diff_parameter`.
    cells_offset : int
        Start each parameter's cell list after this many changed cells (paging through one parameter).
    parameter : str, optional
        Diff only this parameter (``added``/``removed``/``fuzzy_changed`` still describe the whole datasets).
    """
    changed = []
    names = a.parameters.keys() & b.parameters.keys()
    if parameter is not None:
        names = names & {parameter}
    for name in sorted(names):
        pa, pb = a.parameters[name], b.parameters[name]
        if pa == pb:
            continue
        ch = diff_parameter(pa, pb, max_cells=max_cells, cells_offset=cells_offset)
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
