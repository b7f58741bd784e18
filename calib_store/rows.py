"""Row access of the store: the queries every other store module builds on (SQLAlchemy Core on
:mod:`calib_store.tables`, the same on SQLite and PostgreSQL), write transactions, and row → read model.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from datetime import UTC, datetime
from typing import TypeVar

from sqlalchemy import select, update
from sqlalchemy.exc import OperationalError
from sqlmodel import Session

from calib_store import tables as T
from calib_store.errors import Busy, NotFound
from calib_store.info import CalibrationInfo, VersionInfo

R = TypeVar("R")
MAX_VERSION = 2**31 - 1
_VERSION_COLS = (
    T.VERSION.c.number,
    T.VERSION.c.parent,
    T.VERSION.c.author,
    T.VERSION.c.message,
    T.VERSION.c.created_at,
    T.VERSION.c.content_hash,
    T.VERSION.c.released_at,
    T.VERSION.c.released_by,
)


def now() -> str:
    """The current UTC time as stored (ISO 8601 with microseconds)."""
    return datetime.now(UTC).isoformat(timespec="microseconds")


def dt(s: str | None) -> datetime | None:
    return datetime.fromisoformat(s) if s else None


def cal_row(session: Session, name: str):
    """The row of calibration ``name``; :class:`NotFound` if unknown."""
    row = session.connection().execute(select(T.CAL).where(T.CAL.c.name == name)).first()
    if row is None:
        raise NotFound(f"calibration {name!r} not found")
    return row


def version_row(session: Session, cal_id: int, name: str, n: int, *, data: bool = False):
    """Columns of version ``n`` (and its stored ``data`` when asked); :class:`NotFound` if missing."""
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= MAX_VERSION:
        raise NotFound(f"calibration {name!r} has no version {n}")
    v, d = T.VERSION, T.VERSION_DATA
    if data:
        q = select(*_VERSION_COLS, d.c.data).join(
            d, (d.c.calibration_id == v.c.calibration_id) & (d.c.number == v.c.number)
        )
    else:
        q = select(*_VERSION_COLS)
    row = session.connection().execute(q.where(v.c.calibration_id == cal_id, v.c.number == n)).first()
    if row is None:
        raise NotFound(f"calibration {name!r} has no version {n}")
    return row


def cal_info(row, parameter_count: int | None = None) -> CalibrationInfo:
    return CalibrationInfo.model_construct(
        name=row.name,
        description=row.description,
        head_version=row.head_version,
        reference_version=row.reference_version,
        version_count=row.version_count,
        last_author=row.last_author,
        last_message=row.last_message,
        updated_at=dt(row.updated_at),
        parameter_count=parameter_count,
    )


def version_info(name: str, row) -> VersionInfo:
    return VersionInfo.model_construct(
        calibration=name,
        number=row.number,
        parent=row.parent,
        author=row.author,
        message=row.message,
        created_at=dt(row.created_at),
        content_hash=row.content_hash,
        released=row.released_at is not None,
        released_at=dt(row.released_at),
        released_by=row.released_by,
    )


def end_read(session: Session) -> None:
    """End the read transaction the session has open (nothing is held while the caller computes)."""
    if session.in_transaction():
        session.commit()


def begin_write(session: Session) -> None:
    """Begin a write transaction that holds SQLite's write lock from its start (``BEGIN IMMEDIATE``).

    A read transaction left open on ``session`` is ended first: in WAL mode a deferred transaction that read
    and then writes fails at once with "database is locked" when another connection committed in between,
    where one begun IMMEDIATE waits for the lock (busy timeout).  PostgreSQL ignores the option.
    """
    end_read(session)
    session.connection(execution_options={"shiftcal_immediate": True})


def lock_calibration(session: Session, name: str):
    """Start a write transaction holding the calibration's lock; return its (current) row.

    Touching the calibration row takes SQLite's database write lock (others wait up to the busy timeout)
    or PostgreSQL's row lock of that calibration only, so the head read next is current.
    """
    end_read(session)
    res = session.connection().execute(update(T.CAL).where(T.CAL.c.name == name).values(updated_at=T.CAL.c.updated_at))
    if res.rowcount == 0:
        session.rollback()
        raise NotFound(f"calibration {name!r} not found")
    return cal_row(session, name)


_LOCK_MESSAGES = (
    "database is locked",
    "database table is locked",
    "lock timeout",
    "could not obtain lock",
    "deadlock detected",
    "could not serialize",
)


def is_lock_error(exc: BaseException) -> bool:
    """Whether ``exc`` is the database saying "another writer holds the lock" (worth a retry)."""
    return isinstance(exc, OperationalError) and any(m in str(exc.orig).lower() for m in _LOCK_MESSAGES)


def retry_on_contention(fn: Callable[[], R], *, attempts: int = 8, first_wait_s: float = 0.05) -> R:
    """``fn()``, again after a growing pause when the database is locked by another writer.

    Raises :class:`~calib_store.errors.Busy` (no SQL in it) when every attempt met a lock.
    """
    wait = first_wait_s
    for i in range(attempts):
        try:
            return fn()
        except OperationalError as exc:
            if not is_lock_error(exc):
                raise
            if i == attempts - 1:
                raise Busy("the database is busy with other writers; retry shortly") from None
            time.sleep(wait)
            wait = min(wait * 2, 2.0)
    raise AssertionError("unreachable")  # pragma: no cover
