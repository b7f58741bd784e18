"""Read access of the store: calibrations, versions, diffs and parameter history."""

from __future__ import annotations

from sqlalchemy import select
from sqlmodel import Session

from calib_store import tables as T
from calib_store.diff import Diff, diff_datasets
from calib_store.encoding import decode_dataset
from calib_store.errors import NotFound
from calib_store.info import CalibrationInfo, HistoryEntry, VersionInfo
from calib_store.model import Dataset
from calib_store.rows import MAX_VERSION, cal_info, cal_row, dt, version_info, version_row
from calib_store.version_cache import VERSION_CACHE, load_shared


def list_calibrations(session: Session) -> list[CalibrationInfo]:
    """All calibrations, by name."""
    rows = session.connection().execute(select(T.CAL).order_by(T.CAL.c.name)).all()
    return [cal_info(r) for r in rows]


def get_calibration(session: Session, name: str) -> CalibrationInfo:
    """One calibration with ``parameter_count`` of its head; :class:`NotFound` if unknown."""
    row = cal_row(session, name)
    count = None
    if row.head_version:
        count = len(load_shared(session, row.id, name, row.head_version)[0].parameters)
    return cal_info(row, count)


def lookup_version(session: Session, name: str, n: int | None = None) -> tuple[int, str]:
    """``(number, content hash)`` of version ``n`` (head when None) in one small query, nothing decoded.

    Raises
    ------
    NotFound
        Unknown calibration, or no such version (the message names the head).
    """
    c, v = T.CAL, T.VERSION
    if n is not None and (isinstance(n, bool) or not 1 <= int(n) <= MAX_VERSION):
        raise NotFound(f"calibration {name!r} has no version {n}")
    wanted = c.c.head_version if n is None else int(n)
    q = (
        select(c.c.head_version, v.c.number, v.c.content_hash)
        .select_from(c.outerjoin(v, (v.c.calibration_id == c.c.id) & (v.c.number == wanted)))
        .where(c.c.name == name)
    )
    row = session.connection().execute(q).first()
    if row is None:
        raise NotFound(f"unknown calibration {name!r}")
    if row.content_hash is None:
        raise NotFound(f"calibration {name!r} has no version {n} (head is {row.head_version})")
    return int(row.number), str(row.content_hash)


def list_versions(
    session: Session, name: str, *, limit: int | None = None, offset: int = 0, newest_first: bool = False
) -> list[VersionInfo]:
    """Versions of a calibration (oldest first unless ``newest_first``), optionally a page of them.

    The database builds the JSON of the rows and pydantic-core parses it in one call; the versions already
    listed once are kept (they are immutable) and only newer ones and release stamps are read again.
    """
    row = cal_row(session, name)
    out = VERSION_CACHE.versions(session, row)
    if newest_first:
        out.reverse()
    end = None if limit is None else offset + int(limit)
    return out[offset:end] if (offset or end is not None) else out


def get_version(session: Session, name: str, n: int | None = None) -> tuple[VersionInfo, Dataset]:
    """Version ``n`` (head when None) and its dataset (a private copy the caller may change)."""
    cal = cal_row(session, name)
    n = cal.head_version if n is None else n
    row = version_row(session, cal.id, name, n, data=True)
    return version_info(name, row), decode_dataset(row.data, session)


def get_dataset(session: Session, name: str, n: int | None = None) -> Dataset:
    """The dataset of version ``n`` (head when None)."""
    return get_version(session, name, n)[1]


def diff_versions(
    session: Session,
    name: str,
    a: int,
    b: int,
    *,
    max_cells: int | None = None,
    cells_offset: int = 0,
    parameter: str | None = None,
) -> Diff:
    """Per-parameter, per-cell difference from version ``a`` to version ``b``.

    ``max_cells``, ``cells_offset`` and ``parameter`` page through the changed cells (see
    :func:`calib_store.diff.diff_datasets`); by default every changed cell is listed.
    """
    cal = cal_row(session, name)
    da = load_shared(session, cal.id, name, a)[0]
    db = da if a == b else load_shared(session, cal.id, name, b)[0]
    if parameter is not None and parameter not in da.parameters and parameter not in db.parameters:
        raise NotFound(f"calibration {name!r} has no parameter {parameter!r} in version {a} or {b}")
    return diff_datasets(
        da, db, from_version=a, to_version=b, max_cells=max_cells, cells_offset=cells_offset, parameter=parameter
    )


def compare_with_reference(session: Session, name: str) -> Diff:
    """Difference from the released reference version to the working head (INCA reference vs working page)."""
    cal = cal_row(session, name)
    if cal.reference_version is None:
        raise NotFound(f"calibration {name!r} has no released reference version")
    return diff_versions(session, name, cal.reference_version, cal.head_version)


def parameter_history(session: Session, name: str, param: str) -> list[HistoryEntry]:
    """Versions that added, changed or removed ``param``: who, when, why (oldest first)."""
    cal = cal_row(session, name)
    c, v = T.CHANGE, T.VERSION
    q = (
        select(v.c.number, v.c.author, v.c.message, v.c.created_at, c.c.change)
        .join(v, (v.c.calibration_id == c.c.calibration_id) & (v.c.number == c.c.number))
        .where(c.c.calibration_id == cal.id, c.c.parameter == param)
        .order_by(c.c.number)
    )
    rows = session.connection().execute(q).all()
    if not rows:
        raise NotFound(f"calibration {name!r} never had a parameter {param!r}")
    return [
        HistoryEntry.model_construct(
            version=r.number, author=r.author, message=r.message, created_at=dt(r.created_at), change=r.change
        )
        for r in rows
    ]
