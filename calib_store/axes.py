"""Shared axes: curves and maps whose axis refers to a named ``axis`` parameter.

A linked table keeps the breakpoints in its own ``x``/``y`` (so every reader of a table sees its axis),
and names the axis parameter in ``x_ref``/``y_ref``.  The store keeps the two equal:

- :func:`link_axes` runs before every write: a table whose referenced axis parameter changed gets the
  new breakpoints (editing the axis changes every table that uses it); a table whose linked axis was
  edited directly, not through the axis parameter, is refused with a problem naming both;
- :func:`check_links` (part of :func:`calib_store.validation.validate_dataset`) reports a reference to a
  missing parameter, to a parameter that is not an axis, an axis whose length does not fit the table,
  and breakpoints that differ from the axis;
- :func:`resolve_axes` gives the dataset with every linked axis taken from its axis parameter (the
  simulator conversion uses it) and raises ``ValueError`` naming the table and the axis otherwise;
- :func:`users_of` lists the tables that use an axis parameter (editors, diff).
"""

from __future__ import annotations

from calib_store.model import Dataset, Parameter
from calib_store.problems import Problem

_AXES = (("x", "x_ref"), ("y", "y_ref"))


def _axis_len_needed(p: Parameter, axis: str) -> int | None:
    """Breakpoints the values of ``p`` need on ``axis`` (None when the shape does not tell)."""
    v = p.values
    if not isinstance(v, list):
        return None
    if p.kind == "curve" and axis == "x":
        return len(v)
    if p.kind == "map":
        if axis == "y":
            return len(v)
        if v and isinstance(v[0], list):
            return len(v[0])
    return None


def users_of(ds: Dataset, axis_name: str) -> list[tuple[str, str]]:
    """``[(table, "x"|"y"), ...]`` of every curve or map that refers to ``axis_name``."""
    out = []
    for name, p in ds.parameters.items():
        for axis, ref in _AXES:
            if getattr(p, ref) == axis_name:
                out.append((name, axis))
    return out


def _axis_values(ds: Dataset, ref: str) -> list[float] | None:
    a = ds.parameters.get(ref)
    if a is None or a.kind != "axis" or not isinstance(a.values, list):
        return None
    if a.values and isinstance(a.values[0], list):
        return None
    return list(a.values)  # type: ignore[arg-type]


def link_axes(base: Dataset | None, ds: Dataset):
    """``ds`` with every linked axis refreshed from its axis parameter, and the problems of the edit.

    Parameters
    ----------
    base : Dataset or None
        The dataset the edit started from (None for a new calibration).
    ds : Dataset
        The edited dataset (not modified).

    Returns
    -------
    dataset, problems
        A table whose linked breakpoints differ both from the axis parameter and from the base (the
        axis was edited in the table, not in the axis parameter) gives a problem; missing references
        are left to :func:`check_links`.
    """
    problems: list[Problem] = []
    params = dict(ds.parameters)
    changed = False
    for name, p in ds.parameters.items():
        upd = {}
        for axis, ref in _AXES:
            target = getattr(p, ref)
            if target is None:
                continue
            pts = _axis_values(ds, target)
            if pts is None:
                continue  # check_links names the problem
            own = getattr(p, axis)
            if own == pts:
                continue
            old = base.parameters.get(name) if base is not None else None
            # the table's own breakpoints are those of the base: the axis parameter (or the link) changed
            if own is None or (old is not None and getattr(old, axis) == own):
                upd[axis] = pts
            else:
                problems.append(
                    Problem(
                        parameter=name,
                        axis=axis,
                        message=f"axis {axis} of {name!r} is the shared axis {target!r}: edit {target!r} "
                        f"(it changes every table that uses it), or remove the link ({ref}: null)",
                    )
                )
        if upd:
            params[name] = p.model_copy(update=upd)
            changed = True
    if not changed:
        return ds, problems
    return ds.model_copy(update={"parameters": params}), problems


def check_links(ds: Dataset):
    """Problems of the axis links of ``ds``: missing or wrong-kind references, lengths, stale breakpoints."""
    out: list[Problem] = []
    for name, p in ds.parameters.items():
        for axis, ref in _AXES:
            target = getattr(p, ref)
            if target is None:
                continue
            if p.kind not in ("curve", "map") or (p.kind == "curve" and axis == "y"):
                out.append(
                    Problem(parameter=name, axis=axis, message=f"a {p.kind} has no {axis} axis to share ({ref})")
                )
                continue
            a = ds.parameters.get(target)
            if a is None:
                out.append(
                    Problem(
                        parameter=name,
                        axis=axis,
                        message=f"axis {axis} of {name!r} refers to the shared axis {target!r}, "
                        "which is not in the dataset",
                    )
                )
                continue
            pts = _axis_values(ds, target)
            if pts is None:
                out.append(
                    Problem(
                        parameter=name,
                        axis=axis,
                        message=f"axis {axis} of {name!r} refers to {target!r}, which is a {a.kind}, "
                        "not a shared axis (kind 'axis')",
                    )
                )
                continue
            need = _axis_len_needed(p, axis)
            if need is not None and need != len(pts):
                out.append(
                    Problem(
                        parameter=name,
                        axis=axis,
                        message=f"{name!r} has {need} {'values' if axis == 'x' else 'rows'} along {axis} but "
                        f"its shared axis {target!r} has {len(pts)} breakpoints",
                    )
                )
            elif getattr(p, axis) != pts:
                out.append(
                    Problem(
                        parameter=name,
                        axis=axis,
                        message=f"breakpoints of axis {axis} of {name!r} differ from its shared axis {target!r}",
                    )
                )
    return out


def resolve_axes(ds: Dataset) -> Dataset:
    """``ds`` with every linked axis taken from its axis parameter.

    Raises
    ------
    ValueError
        A reference names a missing parameter or a non-axis, or the axis length does not fit the table
        (the message names the table and the axis parameter).
    """
    params = dict(ds.parameters)
    changed = False
    for name, p in ds.parameters.items():
        upd = {}
        for axis, ref in _AXES:
            target = getattr(p, ref)
            if target is None:
                continue
            pts = _axis_values(ds, target)
            if pts is None:
                what = "missing" if target not in ds.parameters else f"a {ds.parameters[target].kind}, not an axis"
                raise ValueError(f"parameter {name!r}: shared axis {target!r} of axis {axis} is {what}")
            need = _axis_len_needed(p, axis)
            if need is not None and need != len(pts):
                raise ValueError(
                    f"parameter {name!r}: {need} values along {axis} but shared axis {target!r} has "
                    f"{len(pts)} breakpoints"
                )
            if getattr(p, axis) != pts:
                upd[axis] = pts
        if upd:
            params[name] = p.model_copy(update=upd)
            changed = True
    return ds.model_copy(update={"parameters": params}) if changed else ds
