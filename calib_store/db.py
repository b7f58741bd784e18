"""Engine and schema of the calibration store (SQLite with WAL and foreign keys).

Schema versioning
-----------------
The schema is a sequence of SQL scripts ``calib_store/migrations/NNNN_name.sql``.  Table
``calib_schema_migrations`` records which have run; :func:`init_db` applies the missing ones in order, each in
its own transaction, so a later release upgrades an existing database in place (``ALTER TABLE``, data
copies) without losing data.  A migration table of our own instead of alembic: the store is a single SQLite
file owned by one application, the scripts are plain SQL that can be reviewed and tested, and there is no
autogeneration or branching to manage; alembic would add a dependency, an ``env.py`` and a second source
of truth for the same DDL.
"""

from __future__ import annotations

import importlib
import re
import sqlite3
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path

from sqlalchemy import event
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.pool import StaticPool
from sqlmodel import SQLModel, create_engine

MIGRATIONS_DIR = Path(__file__).with_name("migrations")
_MIGRATION_RE = re.compile(r"^(\d{4})_([A-Za-z0-9_]+)\.sql$")
#: Other SQLModel modules of calib_store whose tables :func:`init_db` creates (imported if present).
EXTRA_TABLE_MODULES = ("calib_store.runs",)


def make_engine(url: str = "sqlite://", *, echo: bool = False, busy_timeout_ms: int = 10_000) -> Engine:
    """An SQLAlchemy engine set up for the store.

    Parameters
    ----------
    url : str
        ``sqlite:///path/to/file.sqlite3`` (parent directory created if missing) or ``sqlite://`` for an
        in-memory database shared by all sessions (``StaticPool``, for tests).
    busy_timeout_ms : int
        How long a writer waits for another writer's lock, in ms.

    Every connection gets ``foreign_keys=ON``, ``journal_mode=WAL`` (file databases), ``synchronous=NORMAL``
    and the busy timeout.  Transactions are begun explicitly (``BEGIN``) so that SQLite's locking, not the
    driver's implicit transactions, decides who writes first.
    """
    u = make_url(url)
    kwargs: dict = {"echo": echo}
    if u.get_backend_name() == "sqlite":
        kwargs["connect_args"] = {"check_same_thread": False, "timeout": busy_timeout_ms / 1000}
        memory = u.database in (None, "", ":memory:")
        if memory:
            kwargs["poolclass"] = StaticPool
        else:
            Path(u.database).expanduser().parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(url, **kwargs)
    if u.get_backend_name() == "sqlite":

        @event.listens_for(engine, "connect")
        def _on_connect(dbapi_conn, _record):  # pragma: no cover - trivial
            dbapi_conn.isolation_level = None  # we emit BEGIN ourselves
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute(f"PRAGMA busy_timeout={int(busy_timeout_ms)}")
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.close()

        @event.listens_for(engine, "begin")
        def _on_begin(conn):  # pragma: no cover - trivial
            # execution option ``shiftcal_immediate=True``: take the write lock at BEGIN
            immediate = conn.get_execution_options().get("shiftcal_immediate", False)
            conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

    return engine


def _utcnow() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


def available_migrations(directory: Path = MIGRATIONS_DIR) -> list[tuple[int, str, str]]:
    """``(number, name, sql)`` of the migration scripts, in order."""
    out = []
    for p in sorted(directory.iterdir()):
        m = _MIGRATION_RE.match(p.name)
        if m:
            out.append((int(m.group(1)), m.group(2), p.read_text(encoding="utf-8")))
    numbers = [n for n, _, _ in out]
    if numbers != list(range(1, len(numbers) + 1)):
        raise RuntimeError(f"migrations in {directory} must be numbered 1..N without gaps: {numbers}")
    return out


def schema_version(engine: Engine) -> int:
    """Highest applied migration (0 for an empty database)."""
    with engine.connect() as conn:
        exists = conn.exec_driver_sql(
            "SELECT 1 FROM sqlite_master WHERE type='table' AND name='calib_schema_migrations'"
        ).first()
        if not exists:
            return 0
        row = conn.exec_driver_sql("SELECT MAX(version) FROM calib_schema_migrations").first()
        return int(row[0] or 0)


def split_statements(sql: str) -> list[str]:
    """The complete SQL statements of a script (triggers with ``BEGIN ... END`` stay whole)."""
    out, buf = [], ""
    for ch in sql:
        buf += ch
        if ch == ";" and sqlite3.complete_statement(buf):
            if buf.strip(" \t\r\n;"):
                out.append(buf.strip())
            buf = ""
    if buf.strip() and not all(ln.strip().startswith("--") or not ln.strip() for ln in buf.splitlines()):
        raise ValueError(f"incomplete SQL statement at the end of a migration: {buf.strip()[:80]!r}")
    return out


def migrate(engine: Engine, migrations: Iterable[tuple[int, str, str]] | None = None) -> list[int]:
    """Apply the missing migrations in order, each in its own ``BEGIN IMMEDIATE`` transaction.

    The applied set is re-read under the write lock, so two processes starting together apply each
    migration once; a failing migration is rolled back completely.  Returns the numbers applied.
    """
    migrations = list(available_migrations() if migrations is None else migrations)
    applied: list[int] = []
    with engine.connect() as conn:
        raw = conn.connection.driver_connection
        if raw.in_transaction:
            raw.execute("COMMIT")
        raw.execute(
            "CREATE TABLE IF NOT EXISTS calib_schema_migrations (version INTEGER PRIMARY KEY, "
            "name TEXT NOT NULL, applied_at TEXT NOT NULL)"
        )
        for number, name, sql in migrations:
            statements = split_statements(sql)
            raw.execute("BEGIN IMMEDIATE")
            try:
                done = raw.execute("SELECT 1 FROM calib_schema_migrations WHERE version = ?", (number,)).fetchone()
                if done is None:
                    for stmt in statements:
                        raw.execute(stmt)
                    raw.execute("INSERT INTO calib_schema_migrations VALUES (?, ?, ?)", (number, name, _utcnow()))
                    applied.append(number)
                raw.execute("COMMIT")
            except BaseException:
                raw.execute("ROLLBACK")
                raise
    return applied


def init_db(engine: Engine, migrations: Iterable[tuple[int, str, str]] | None = None) -> list[int]:
    """Create or upgrade the schema: store migrations, then tables of other calib_store modules.

    Other SQLModel tables (``calib_store.runs`` if present) are created with ``create_all`` (existing tables
    are left alone).  Returns the store migrations applied.
    """
    from calib_store import tables

    applied = migrate(engine, migrations)
    for mod in EXTRA_TABLE_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
    others = [t for name, t in SQLModel.metadata.tables.items() if name not in tables.STORE_TABLES]
    if others:
        # under the write lock, so that processes starting together do not race on CREATE TABLE
        with engine.connect() as conn:
            conn = conn.execution_options(shiftcal_immediate=True)
            with conn.begin():
                SQLModel.metadata.create_all(conn, tables=others)
    return applied
