"""Caches of the store: decoded datasets by content hash, and the version listing of each calibration."""

from __future__ import annotations

import threading
import weakref

from pydantic import TypeAdapter
from sqlalchemy import func, literal, select
from sqlmodel import Session

from calib_store import tables as T
from calib_store.hashing import CACHE, Fragments
from calib_store.info import VersionInfo
from calib_store.model import Dataset
from calib_store.rows import dt, version_row

_VERSION_LIST = TypeAdapter(list[VersionInfo])


def load_shared(session: Session, cal_id: int, name: str, n: int) -> tuple[Dataset, Fragments | None, str]:
    """Dataset of version ``n`` from the decoded-version cache (read-only use!), else from the database;
    with the fragments of its content hash (if known) and the content hash."""
    from calib_store.encoding import decode_dataset

    row = version_row(session, cal_id, name, n)
    hit = CACHE.get(row.content_hash)
    if hit is not None:
        return hit[0], hit[1], row.content_hash
    ds = decode_dataset(version_row(session, cal_id, name, n, data=True).data, session)
    CACHE.put(row.content_hash, ds)
    return ds, None, row.content_hash


def _listing_query(session: Session, cal_id: int, name: str, first: int):
    """The versions ``>= first`` of a calibration as one JSON array built by the database."""
    v = T.VERSION
    sub = (
        select(
            v.c.number,
            v.c.parent,
            v.c.author,
            v.c.message,
            v.c.created_at,
            v.c.content_hash,
            v.c.released_at,
            v.c.released_by,
        )
        .where(v.c.calibration_id == cal_id, v.c.number >= first)
        .order_by(v.c.number)
        .subquery()
    )
    fields = [
        literal("calibration"),
        literal(name),
        literal("number"),
        sub.c.number,
        literal("parent"),
        sub.c.parent,
        literal("author"),
        sub.c.author,
        literal("message"),
        sub.c.message,
        literal("created_at"),
        sub.c.created_at,
        literal("content_hash"),
        sub.c.content_hash,
        literal("released"),
        sub.c.released_at.isnot(None),
        literal("released_at"),
        sub.c.released_at,
        literal("released_by"),
        sub.c.released_by,
    ]
    if session.get_bind().dialect.name == "postgresql":
        from sqlalchemy.dialects.postgresql import aggregate_order_by

        return select(func.json_agg(aggregate_order_by(func.json_build_object(*fields), sub.c.number)))
    return select(func.json_group_array(func.json_object(*fields)))


class VersionListCache:
    """Per engine and calibration: the VersionInfo of versions 1..k, extended with the versions written since.

    Versions are immutable and numbered 1..head without gaps; only the release stamp changes (once, from
    unreleased to released) and only the head can be deleted.  A listing therefore reads the calibration
    row, the released versions (partial index) and the rows after the cached ones; the last cached version
    is re-read too, so a head deleted and written again is noticed (then the list is rebuilt).
    """

    def __init__(self) -> None:
        self._by_engine: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._lock = threading.Lock()

    def _fetch(self, session: Session, cal_id: int, name: str, first: int) -> list[VersionInfo]:
        blob = session.connection().execute(_listing_query(session, cal_id, name, first)).scalar()
        if blob is None:
            return []
        if not isinstance(blob, str | bytes):  # psycopg hands json as Python objects
            return _VERSION_LIST.validate_python(blob)
        return _VERSION_LIST.validate_json(blob)

    def versions(self, session: Session, cal) -> list[VersionInfo]:
        engine = session.get_bind()
        key = (cal.id, cal.created_at, cal.name)
        with self._lock:
            cached = list(self._by_engine.get(engine, {}).get(key, []))
        head = cal.head_version
        cached = cached[:head]
        if cached:
            tail = self._fetch(session, cal.id, cal.name, len(cached))
            last = cached[-1]
            if not tail or (tail[0].created_at, tail[0].content_hash) != (last.created_at, last.content_hash):
                cached, tail = [], self._fetch(session, cal.id, cal.name, 1)
            else:
                tail = tail[1:]
        else:
            tail = self._fetch(session, cal.id, cal.name, 1)
        out = cached + tail
        if len(out) != head or (out and out[-1].number != head):  # not contiguous: never cache it
            return self._fetch(session, cal.id, cal.name, 1)
        if cached:
            v = T.VERSION
            released = (
                session.connection()
                .execute(
                    select(v.c.number, v.c.released_at, v.c.released_by).where(
                        v.c.calibration_id == cal.id, v.c.released_at.isnot(None)
                    )
                )
                .all()
            )
            for number, stamp, by in released:
                k = number - 1
                if 0 <= k < len(cached) and not out[k].released:
                    out[k] = out[k].model_copy(update={"released": True, "released_at": dt(stamp), "released_by": by})
        with self._lock:
            self._by_engine.setdefault(engine, {})[key] = out
        return list(out)

    def clear(self) -> None:
        with self._lock:
            self._by_engine.clear()


VERSION_CACHE = VersionListCache()


def clear_caches() -> None:
    """Forget cached datasets and version lists (benchmarks measure the cold path with this)."""
    VERSION_CACHE.clear()
    CACHE.clear()
