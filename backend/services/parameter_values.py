"""A parameter's value across the versions that changed it (the editor's history panel)."""

from __future__ import annotations

from typing import Any

from sqlmodel import Session

from calib_store import store


def parameter_values(session: Session, name: str, param: str) -> list[dict[str, Any]]:
    """Every version that added, changed or removed ``param``, with the parameter as it was in that version.

    Returns
    -------
    list of dict
        ``{version, author, message, created_at, change, released, parameter}`` oldest first;
        ``parameter`` is the parameter's dict (``kind``, ``values``, axes, unit …) or ``None`` once removed
        (for ``@fuzzy``: the fuzzy system).

    Raises
    ------
    calib_store.errors.NotFound
        Unknown calibration, or a parameter it never had.
    """
    entries = store.parameter_history(session, name, param)
    released = {v.number for v in store.list_versions(session, name) if v.released}
    out = []
    for e in entries:
        ds = store.get_dataset(session, name, e.version)
        if param == "@fuzzy":  # the fuzzy system, as parameter_history names it
            value = None if ds.fuzzy is None else ds.fuzzy.model_dump(mode="json")
        else:
            p = ds.parameters.get(param)
            value = None if p is None else p.model_dump(mode="json")
        out.append(
            {
                "version": e.version,
                "author": e.author,
                "message": e.message,
                "created_at": e.created_at,
                "change": e.change,
                "released": e.version in released,
                "parameter": value,
            }
        )
    return out
