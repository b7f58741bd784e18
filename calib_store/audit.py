"""The audit log: append-only and hash-chained (table ``audit_log`` of revision 0003, :mod:`calib_store.tables`).

Each entry records who (``actor``, ``role``), what (``action``, ``target``, ``outcome``, ``details``), when
(``at``, UTC), from where (``client``) and the content hash of what was written.  Its ``entry_hash`` is

    SHA-256( prev_hash  "\\n"  canonical JSON of the entry's fields )

with ``prev_hash`` the previous entry's ``entry_hash`` (64 zeros for the first).  Database triggers refuse
UPDATE and DELETE; someone who bypasses them (editing the file) breaks the chain at the entry changed, and
:func:`verify_chain` names it.  Appends take the write lock, so two writers cannot fork the chain.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import insert, select, text
from sqlmodel import Session

from calib_store.rows import inserted_id
from calib_store.tables import AUDIT

GENESIS = "0" * 64
_PG_AUDIT_LOCK = 0x5C_A1_A0  # advisory lock key of the audit appenders (PostgreSQL)
FIELDS = ("at", "actor", "role", "action", "target", "outcome", "client", "content_hash", "details")
"""The fields covered by an entry's hash, in this order."""


@dataclass(frozen=True)
class AuditEntry:
    """One entry of the audit log."""

    id: int
    at: str
    actor: str
    role: str
    action: str
    target: str
    outcome: str
    client: str
    content_hash: str
    details: str
    prev_hash: str
    entry_hash: str

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["details"] = json.loads(self.details or "{}")
        return d


@dataclass(frozen=True)
class ChainCheck:
    """Result of :func:`verify_chain`: ``ok`` and the first entry that does not match, if any."""

    ok: bool
    entries: int
    first_bad_id: int | None = None
    reason: str = ""
    head_hash: str = GENESIS


def entry_hash(prev_hash: str, fields: dict[str, str]) -> str:
    """The hash of an entry from its predecessor's hash and its :data:`FIELDS`."""
    canon = json.dumps([fields[k] for k in FIELDS], ensure_ascii=False, separators=(",", ":"))
    return hashlib.sha256(f"{prev_hash}\n{canon}".encode()).hexdigest()


_COLS = "id, at, actor, role, action, target, outcome, client, content_hash, details, prev_hash, entry_hash"


def _entry(row) -> AuditEntry:
    return AuditEntry(**{k: getattr(row, k) for k in _COLS.split(", ")})


def append(
    session: Session,
    *,
    actor: str,
    action: str,
    outcome: str = "ok",
    role: str = "",
    target: str = "",
    client: str = "",
    content_hash: str = "",
    details: dict[str, Any] | None = None,
    at: datetime | None = None,
) -> AuditEntry:
    """Append one entry (its own transaction, under the write lock) and commit.

    Parameters
    ----------
    actor, role : str
        Who: the signed-in user name and the role they acted with.
    action : str
        What: the API operation (e.g. ``create_version``) or an event (``login``, ``login_failed``).
    target : str
        The path or object acted on.
    outcome : str
        ``ok``, ``denied`` or ``failed``.
    client : str
        From where: the client address.
    content_hash : str
        SHA-256 of the content written (the new version's content hash, else the request body's).
    details : dict
        Further facts (status, version number, run id...), stored as canonical JSON.
    """
    fields = {
        "at": (at or datetime.now(UTC)).astimezone(UTC).isoformat(timespec="microseconds"),
        "actor": actor,
        "role": role,
        "action": action,
        "target": target[:2000],
        "outcome": outcome,
        "client": client[:200],
        "content_hash": content_hash,
        "details": json.dumps(details or {}, sort_keys=True, separators=(",", ":"), default=str),
    }
    if session.in_transaction():
        session.commit()
    try:
        conn = session.connection(execution_options={"shiftcal_immediate": True})
        if conn.dialect.name == "postgresql":  # one appender at a time (SQLite: BEGIN IMMEDIATE above)
            conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_AUDIT_LOCK})
        last = conn.execute(select(AUDIT.c.entry_hash).order_by(AUDIT.c.id.desc()).limit(1)).first()
        prev = last.entry_hash if last else GENESIS
        h = entry_hash(prev, fields)
        res = conn.execute(insert(AUDIT).values(**fields, prev_hash=prev, entry_hash=h))
        new_id = inserted_id(res)
        session.commit()
    except Exception:
        session.rollback()
        raise
    return AuditEntry(id=new_id, prev_hash=prev, entry_hash=h, **fields)


def list_entries(
    session: Session,
    *,
    limit: int = 100,
    offset: int = 0,
    actor: str | None = None,
    action: str | None = None,
    newest_first: bool = True,
) -> list[AuditEntry]:
    """Entries, newest first by default, optionally of one actor or action."""
    where: list[str] = []
    params: dict[str, object] = {"l": limit, "o": offset}
    if actor:
        where.append("actor = :a")
        params["a"] = actor
    if action:
        where.append("action = :x")
        params["x"] = action
    sql = (
        f"SELECT {_COLS} FROM audit_log {'WHERE ' + ' AND '.join(where) if where else ''} "
        f"ORDER BY id {'DESC' if newest_first else 'ASC'} LIMIT :l OFFSET :o"
    )
    return [_entry(r) for r in session.connection().execute(text(sql), params)]


def iter_entries(session: Session, batch: int = 1000):
    """Every entry, oldest first, read in batches."""
    last = 0
    while True:
        rows = (
            session.connection()
            .execute(text(f"SELECT {_COLS} FROM audit_log WHERE id > :i ORDER BY id LIMIT :n"), {"i": last, "n": batch})
            .all()
        )
        if not rows:
            return
        for r in rows:
            yield _entry(r)
        last = rows[-1].id


def verify_chain(session: Session) -> ChainCheck:
    """Recompute every entry's hash from its fields and its predecessor; the first mismatch, if any."""
    prev = GENESIS
    n = 0
    for e in iter_entries(session):
        n += 1
        if e.prev_hash != prev:
            return ChainCheck(
                False,
                n,
                e.id,
                f"entry {e.id} does not follow the entry before it (an entry was removed or inserted)",
                prev,
            )
        fields = {k: getattr(e, k) for k in FIELDS}
        if entry_hash(prev, fields) != e.entry_hash:
            return ChainCheck(False, n, e.id, f"entry {e.id} was changed after it was written", prev)
        prev = e.entry_hash
    return ChainCheck(True, n, None, "", prev)


def export_csv(session: Session) -> str:
    """The whole log as CSV (header ``id, at, actor, ..., prev_hash, entry_hash``), oldest first."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(_COLS.split(", "))
    for e in iter_entries(session):
        w.writerow([getattr(e, k) for k in _COLS.split(", ")])
    return buf.getvalue()
