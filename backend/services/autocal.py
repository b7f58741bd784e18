"""Saving what the auto-calibration fitted (``backend.sim.autocal`` only computes it).

``shiftcal autocal --save NAME`` stores the fitted gradient tables as a new version of calibration
``NAME``; the numeric core neither imports nor writes the calibration store, so the writing lives here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sqlmodel import Session

from calib_store.info import VersionInfo
from calib_store.store import create_version, get_calibration, make_engine

if TYPE_CHECKING:
    from backend.sim.autocal import AutocalResult


def save_version(
    result: AutocalResult,
    name: str,
    *,
    database_url: str | None = None,
    author: str = "autocal",
    base_version: int | None = None,
    message: str | None = None,
) -> VersionInfo:
    """Store the fitted tables as a new version of calibration ``name``.

    Parameters
    ----------
    result : AutocalResult
        What :func:`backend.sim.autocal.autocal` returned.
    name : str
        Calibration to add the version to.
    database_url : str, optional
        SQLAlchemy URL of the store (default: ``SHIFTCAL_DATABASE_URL`` / the server settings).
    author, message : str
        Version metadata (the message defaults to a summary of the fit).
    base_version : int, optional
        Version the new one derives from (default: the calibration's head).

    Returns
    -------
    VersionInfo
        The new version. Store errors (unknown calibration, conflict, validation) propagate with their
        messages.
    """
    msg = message or (
        f"autocal: gradient tables from {result.report.get('runs')} simulated runs, "
        f"rms {result.report.get('rms_grade_sin', float('nan')):.4f} sin α"
    )
    return save_changes(
        result.changes(), name, message=msg, database_url=database_url, author=author, base_version=base_version
    )


def save_changes(
    changes: dict,
    name: str,
    *,
    message: str,
    database_url: str | None = None,
    author: str = "autocal",
    base_version: int | None = None,
) -> VersionInfo:
    """Store parameter ``changes`` (``{name: {"values": ...}}``) as a new version of calibration ``name``
    (``shiftcal autocal --save``, ``shiftcal delay --save``). Store errors propagate with their messages."""
    if database_url is None:
        from backend.settings import get_settings

        database_url = get_settings().database_url
    engine = make_engine(database_url)
    try:
        with Session(engine) as session:
            base = base_version if base_version is not None else get_calibration(session, name).head_version
            return create_version(session, name, base_version=base, author=author, message=message, changes=changes)
    finally:
        engine.dispose()


def cli_main(argv: list[str]) -> int:
    """``shiftcal autocal``: :func:`backend.sim.autocal.cli_main` with the store behind ``--save``."""
    from backend.sim.autocal import cli_main as fit_main

    return fit_main(argv, save=save_version)
